use clap::Parser;

fn main() {
    let cli = evasion::cli::Cli::parse();
    if let Err(e) = evasion::cli::run(cli) {
        eprintln!("error: {}", one_line(&e));
        let code = if e.is::<evasion::dashboard::NotATerminal>() {
            evasion::dashboard::NOT_A_TERMINAL_EXIT_CODE
        } else {
            1
        };
        std::process::exit(code);
    }
}

/// The error and its causes on one line. A cause whose text the message already quotes (many
/// library errors embed their source) is not repeated.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line.replace('\n', " ")
}
