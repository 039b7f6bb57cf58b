//! Per-episode curves kept at bounded size, so a dashboard left running for hours still draws its
//! charts in constant time.

/// A curve over episodes, averaged into at most `max_points` buckets: when the buckets run out,
/// neighbours merge pairwise and the bucket width doubles, so old and new episodes are always
/// drawn at the same resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    bucket_width: u64,
    max_points: usize,
    buckets: Vec<Bucket>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Bucket {
    sum_x: f64,
    sum_y: f64,
    count: u64,
}

impl Bucket {
    fn merge(self, other: Bucket) -> Bucket {
        Bucket {
            sum_x: self.sum_x + other.sum_x,
            sum_y: self.sum_y + other.sum_y,
            count: self.count + other.count,
        }
    }
}

impl Series {
    /// An empty curve drawn with at most `max_points` points (at least 2).
    pub fn new(max_points: usize) -> Self {
        Series {
            bucket_width: 1,
            max_points: max_points.max(2),
            buckets: Vec::new(),
        }
    }

    pub fn push(&mut self, x: f64, y: f64) {
        match self.buckets.last_mut() {
            Some(b) if b.count < self.bucket_width => {
                b.sum_x += x;
                b.sum_y += y;
                b.count += 1;
            }
            _ => self.buckets.push(Bucket {
                sum_x: x,
                sum_y: y,
                count: 1,
            }),
        }
        if self.buckets.len() > self.max_points {
            self.buckets = self
                .buckets
                .chunks(2)
                .map(|pair| pair.iter().copied().reduce(Bucket::merge).unwrap())
                .collect();
            self.bucket_width *= 2;
        }
    }

    /// The points to draw: each bucket's mean x and mean y.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.buckets
            .iter()
            .map(|b| (b.sum_x / b.count as f64, b.sum_y / b.count as f64))
            .collect()
    }

    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// Episodes averaged into each point.
    pub fn bucket_width(&self) -> u64 {
        self.bucket_width
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_merges_pairs_when_full_and_keeps_means() {
        let mut s = Series::new(4);
        for i in 0..5 {
            s.push(i as f64, (10 * i) as f64);
        }
        // Five points into four buckets: pairs merged, width 2.
        assert_eq!(s.bucket_width(), 2);
        assert_eq!(s.points(), vec![(0.5, 5.0), (2.5, 25.0), (4.0, 40.0)]);
        s.push(5.0, 50.0);
        assert_eq!(s.points().last(), Some(&(4.5, 45.0)));
    }
}
