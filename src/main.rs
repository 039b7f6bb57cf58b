use clap::Parser;

fn main() {
    let cli = evasion::cli::Cli::parse();
    if let Err(e) = evasion::cli::run(cli) {
        // One line: the error and its causes, joined.
        eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
        std::process::exit(1);
    }
}
