use clap::Parser;

fn main() {
    let cli = evasion::cli::Cli::parse();
    if let Err(e) = evasion::cli::run(cli) {
        // One line: the error and its causes, joined.
        eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
        let code = if e.is::<evasion::dashboard::NotATerminal>() {
            evasion::dashboard::NOT_A_TERMINAL_EXIT_CODE
        } else {
            1
        };
        std::process::exit(code);
    }
}
