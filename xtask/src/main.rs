fn main() {
    eprintln!("xtask: bundling arrives with the plugin (issue 4)");
    std::process::exit(2);
}
