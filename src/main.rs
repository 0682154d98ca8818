fn main() {
    std::process::exit(spinup::cli::main());
}
