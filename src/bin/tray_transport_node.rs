//! `tray_transport_node`: the ROS 2 node (a thin layer over the library; see `tray_transport::ros`).

use tray_transport::ros::{node, params};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let parsed = params::parse(&args, &|k| std::env::var(k).ok());
    let level = match &parsed {
        Ok(params::Parsed::Run(a)) => a.log_level.clone(),
        _ => None,
    };
    let mut logger = env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info,rustdds=error,ros2_client=warn"));
    if let Some(level) = level {
        logger.parse_filters(&format!("{},rustdds=error,ros2_client=warn", level.to_ascii_lowercase()));
    }
    logger.init();
    match parsed {
        Ok(params::Parsed::Help) => println!("{}", params::USAGE),
        Ok(params::Parsed::Run(a)) => {
            if let Err(e) = node::run(*a) {
                log::error!("{e}");
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("tray_transport_node: {e}\n\n{}", params::USAGE);
            std::process::exit(2);
        }
    }
}
