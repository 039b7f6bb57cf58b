use super::*;

/// Reads width and height from a PNG's IHDR chunk after checking the
/// signature: bytes 0..8 signature, 8..12 chunk length, 12..16 "IHDR",
/// 16..20 width, 20..24 height (big endian).
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert!(bytes.len() > 24, "PNG too short");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

fn curves() -> Vec<CurveSeries> {
    let x: Vec<f64> = (0..=10).map(|i| i as f64 * 50_000.0).collect();
    let mean: Vec<f64> = (0..=10).map(|i| i as f64 / 12.0).collect();
    vec![
        CurveSeries {
            label: "tabular Q".into(),
            x: x.clone(),
            low: mean.iter().map(|m| m - 0.05).collect(),
            high: mean.iter().map(|m| m + 0.05).collect(),
            mean: mean.clone(),
        },
        CurveSeries {
            label: "DQN".into(),
            x,
            low: mean.iter().map(|m| m * 0.5).collect(),
            high: mean.iter().map(|m| (m * 1.5).min(1.0)).collect(),
            mean: mean.iter().map(|m| m * 0.9).collect(),
        },
    ]
}

fn points() -> Vec<PointSeries> {
    vec![
        PointSeries {
            label: "tabular Q".into(),
            n: vec![1, 2, 3, 4],
            value: vec![0.9, 0.7, 0.5, 0.2],
            low: vec![0.8, 0.6, 0.4, 0.1],
            high: vec![0.95, 0.8, 0.6, 0.3],
        },
        PointSeries {
            label: "DQN".into(),
            n: vec![4, 3, 2, 1],
            value: vec![0.3, 0.6, 0.8, 0.95],
            low: vec![0.2, 0.5, f64::NAN, 0.9],
            high: vec![0.4, 0.7, f64::NAN, 1.0],
        },
    ]
}

fn assert_outputs(stem: &Path, must_contain: &[&str]) {
    let svg = std::fs::read_to_string(with_appended_extension(stem, "svg")).unwrap();
    for text in must_contain {
        assert!(svg.contains(text), "SVG lacks {text:?}");
    }
    let png = std::fs::read(with_appended_extension(stem, "png")).unwrap();
    assert_eq!(png_size(&png), (PLOT_WIDTH, PLOT_HEIGHT));
}

#[test]
fn learning_curves_writes_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("curves");
    learning_curves(&stem, "Learning curves", &curves()).unwrap();
    assert_outputs(
        &stem,
        &[
            "Learning curves",
            "tabular Q",
            "DQN",
            "env steps",
            "success rate",
            "500k",
        ],
    );
}

#[test]
fn learning_curves_tolerates_missing_bounds_and_single_point() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("nested/dir/one.seed");
    let series = [CurveSeries {
        label: "single seed".into(),
        x: vec![1000.0],
        mean: vec![0.4],
        low: vec![f64::NAN],
        high: vec![f64::NAN],
    }];
    learning_curves(&stem, "t", &series).unwrap();
    // The extension is appended, not substituted for ".seed".
    assert_outputs(&stem, &["single seed"]);
}

#[test]
fn success_vs_pursuers_writes_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("pursuers");
    success_vs_pursuers(&stem, "Success vs pursuers (greedy pursuers)", &points()).unwrap();
    assert_outputs(
        &stem,
        &[
            "greedy pursuers",
            "tabular Q",
            "DQN",
            "pursuers",
            "success rate",
        ],
    );
}

#[test]
fn empty_series_list_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("empty");
    let err = learning_curves(&stem, "t", &[]).unwrap_err();
    assert!(matches!(err, PlotError::NoSeries { .. }));
    // The message says what is wrong and names the figure.
    let msg = err.to_string();
    assert!(msg.contains("no series") && msg.contains("empty"), "{msg}");
    let err = success_vs_pursuers(&stem, "t", &[]).unwrap_err();
    assert!(matches!(err, PlotError::NoSeries { .. }));
    assert!(!with_appended_extension(&stem, "svg").exists());
    assert!(!with_appended_extension(&stem, "png").exists());
}

#[test]
fn malformed_series_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let stem = dir.path().join("bad");
    let mut s = curves();
    s[1].low.pop();
    let err = learning_curves(&stem, "t", &s).unwrap_err();
    assert!(matches!(err, PlotError::InvalidSeries { ref label, .. } if label == "DQN"));

    let mut p = points();
    p[0].value[2] = f64::NAN;
    let err = success_vs_pursuers(&stem, "t", &p).unwrap_err();
    assert!(err.to_string().contains("tabular Q"), "{err}");

    let empty = [PointSeries {
        label: "none".into(),
        n: vec![],
        value: vec![],
        low: vec![],
        high: vec![],
    }];
    let err = success_vs_pursuers(&stem, "t", &empty).unwrap_err();
    assert!(err.to_string().contains("no points"), "{err}");
}

#[test]
fn unwritable_path_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    // A regular file where a directory is needed.
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let stem = blocker.join("plot");
    let err = learning_curves(&stem, "t", &curves()).unwrap_err();
    assert!(err.to_string().contains("file"), "{err}");
}

#[test]
fn step_labels_are_compact() {
    assert_eq!(format_steps(0.0), "0");
    assert_eq!(format_steps(250.0), "250");
    assert_eq!(format_steps(250_000.0), "250k");
    assert_eq!(format_steps(1_500_000.0), "1.5M");
    assert_eq!(format_steps(2e9), "2G");
}

#[test]
fn finite_runs_split_on_missing_bounds() {
    let nan = f64::NAN;
    let low = [0.0, 0.1, nan, 0.2, 0.3, 0.4];
    let high = [1.0, 1.0, 1.0, nan, 1.0, 1.0];
    assert_eq!(finite_runs(&low, &high), vec![0..2, 4..6]);
}
