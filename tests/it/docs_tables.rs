//! Every results table the README and `docs/` quote is the table its file holds: a quoted table
//! sits between `<!-- results: FILE -->` and `<!-- end results -->` and must equal FILE's first
//! table (`data/study/sync_tables.py` rewrites them after `data/study/ship.py` or a study script
//! has run).

use std::fs;
use std::path::Path;

const OPEN: &str = "<!-- results: ";
const CLOSE: &str = "<!-- end results -->";

/// The first run of `|` lines of `text`.
fn first_table(text: &str) -> String {
    text.lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .map(|l| format!("{l}\n"))
        .collect()
}

/// (quoted file, quoted text) of every block of `doc`; a block left open is an error.
fn blocks(doc: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut rest = doc;
    while let Some(i) = rest.find(OPEN) {
        let after = &rest[i + OPEN.len()..];
        let end_name = after
            .find(" -->")
            .ok_or("a results comment is not closed")?;
        let name = after[..end_name].to_string();
        let body_start = after[end_name..]
            .find('\n')
            .ok_or("nothing after a results comment")?;
        let body = &after[end_name + body_start + 1..];
        let close = body
            .find(CLOSE)
            .ok_or_else(|| format!("the block of {name} has no {CLOSE}"))?;
        out.push((name, body[..close].to_string()));
        rest = &body[close + CLOSE.len()..];
    }
    Ok(out)
}

#[test]
fn block_parsing_finds_quoted_tables_and_refuses_an_open_one() {
    let doc = "text\n<!-- results: a.md -->\n| x |\n|---|\n<!-- end results -->\nmore\n";
    assert_eq!(
        blocks(doc).unwrap(),
        vec![("a.md".to_string(), "| x |\n|---|\n".to_string())]
    );
    assert!(blocks("<!-- results: a.md -->\n| x |\n")
        .unwrap_err()
        .contains("no <!-- end results -->"));
    assert_eq!(
        first_table("intro\n| a |\n| b |\n\nafter\n| c |\n"),
        "| a |\n| b |\n"
    );
}

#[test]
fn the_docs_quote_their_results_files_exactly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![root.join("README.md")];
    for entry in fs::read_dir(root.join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            docs.push(path);
        }
    }
    let mut quoted = 0;
    for doc in &docs {
        let text = fs::read_to_string(doc).unwrap();
        for (name, body) in blocks(&text).unwrap_or_else(|e| panic!("{}: {e}", doc.display())) {
            let file = fs::read_to_string(root.join(&name))
                .unwrap_or_else(|e| panic!("{} quotes {name}: {e}", doc.display()));
            assert_eq!(
                body,
                first_table(&file),
                "{} quotes {name}, whose table differs: run python3 data/study/sync_tables.py",
                doc.display()
            );
            quoted += 1;
        }
    }
    // The tables of the shipped policies and the studies are quoted this way.
    assert!(quoted >= 5, "only {quoted} quoted tables found");
}

/// The ship's tables, its standing table and the shipped policies' sidecars are what
/// `data/study/ship.py` renders from its JSON records (`data/study/test_ship.py`: equal files,
/// and a drifted record refused); its reuse smoke runs need a release binary and stay out.
#[test]
fn the_ship_tables_and_sidecars_render_from_their_records() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new("python3")
        .arg("data/study/test_ship.py")
        .current_dir(root)
        .env_remove("EVASION_BIN")
        .output()
        .expect("python3 runs (the Python tests need it too)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "data/study/test_ship.py:\n{stderr}");
    assert!(stderr.contains("OK"), "{stderr}");
}
