//! `tray-transport`: the command-line interface (a thin layer over the library).
fn main() {
    eprintln!("tray-transport: under construction");
    std::process::exit(2);
}
