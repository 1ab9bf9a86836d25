//! `tray_transport_node`: the ROS 2 node (a thin layer over the library).
fn main() {
    eprintln!("tray_transport_node: under construction");
    std::process::exit(2);
}
