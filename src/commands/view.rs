//! `tson view`: serves the WebGPU viewer for a fit's maps (and its capture set), on loopback unless
//! told otherwise; elsewhere it warns that the maps are served to the network and prints the URLs,
//! with the server's token, at which this machine's interfaces reach it.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
use std::path::PathBuf;

use clap::Args;
use tson_engine::maps::summary::{CapturesFound, Summary};
use tson_viewer::{serve, Config, Serving, TIMEOUT};

use crate::error::{CliError, CliResult};

/// Serve the viewer for MAPS (a `tson fit` folder): the page relights the sample on WebGPU with
/// the engine's WGSL, beside the captures (--captures, default: the capture set the fit names).
/// Prints the URL; Ctrl-C stops it.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A maps folder of `tson fit` (maps.exr and summary.json).
    pub maps: PathBuf,
    /// The capture set shown beside the model (default: the one the maps' summary.json names).
    #[arg(long)]
    pub captures: Option<PathBuf>,
    /// The TCP port to listen on; 0 picks a free one.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// The address to listen on. On loopback (the default) requests must name a loopback host;
    /// on any other address (0.0.0.0: every interface) the maps are served to the network, and
    /// only to requests that carry the random token of the printed URL.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
}

pub fn run(args: ViewArgs, _verbose: bool) -> CliResult {
    if !args.maps.join("maps.exr").is_file() {
        return Err(CliError::input(format!(
            "{}: no maps.exr (a `tson fit --out` folder is expected)",
            args.maps.display()
        )));
    }
    let captures = match &args.captures {
        Some(dir) => Some(dir.clone()),
        None => fitted_captures(&args.maps),
    };
    let config = Config { maps: args.maps.clone(), captures, bind: args.bind, port: args.port, timeout: TIMEOUT };
    let open = args.open;
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    runtime
        .block_on(serve(
            config,
            move |serving| {
                let urls = page_urls(serving);
                println!("tson viewer at {} (Ctrl-C to stop)", urls[0]);
                for url in &urls[1..] {
                    println!("tson viewer also at {url}");
                }
                use std::io::Write;
                let _ = std::io::stdout().flush();
                if open {
                    let _ = std::process::Command::new("xdg-open").arg(&urls[0]).spawn();
                }
            },
            async {
                let _ = tokio::signal::ctrl_c().await;
            },
        ))
        .map_err(CliError::input)
}

/// The page's URLs: at the bound address, or, bound to every interface, at each address of this
/// machine's that is up and not loopback (IPv6 link-local ones, which need a zone, left out),
/// with a warning on standard error wherever the maps reach the network.
fn page_urls(serving: &Serving) -> Vec<String> {
    let bound = serving.addr.ip();
    if serving.access.token().is_none() {
        return vec![serving.url(bound)];
    }
    eprintln!(
        "tson: warning: listening on {}, which serves the maps to the network: anyone who can reach \
         this machine and has the URL below, with its token, can read them",
        serving.addr
    );
    if !bound.is_unspecified() {
        return vec![serving.url(bound)];
    }
    let mut hosts: Vec<IpAddr> = interface_addresses()
        .into_iter()
        .filter(|a| !a.is_loopback() && (bound.is_ipv6() || a.is_ipv4()))
        .filter(|a| !matches!(a, IpAddr::V6(v6) if v6.segments()[0] & 0xffc0 == 0xfe80))
        .collect();
    hosts.sort_by_key(|a| (a.is_ipv6(), *a));
    hosts.dedup();
    if hosts.is_empty() {
        eprintln!("tson: warning: this machine has no network address up; it is reached on loopback only");
        hosts.push(if bound.is_ipv4() { IpAddr::V4(Ipv4Addr::LOCALHOST) } else { IpAddr::V6(Ipv6Addr::LOCALHOST) });
    }
    hosts.into_iter().map(|h| serving.url(h)).collect()
}

/// The addresses of this machine's network interfaces that are up.
fn interface_addresses() -> Vec<IpAddr> {
    let mut out = Vec::new();
    let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs gives a list that is read here, entry by entry, and freed once.
    if unsafe { libc::getifaddrs(&mut list) } != 0 {
        return out;
    }
    let mut at = list;
    while !at.is_null() {
        // SAFETY: `at` is an entry of the list, and `ifa_addr`, where not null, a socket address
        // whose family says which of the two it is.
        let entry = unsafe { &*at };
        if !entry.ifa_addr.is_null() && entry.ifa_flags & libc::IFF_UP as u32 != 0 {
            match i32::from(unsafe { (*entry.ifa_addr).sa_family }) {
                libc::AF_INET => {
                    let sin = unsafe { &*(entry.ifa_addr as *const libc::sockaddr_in) };
                    out.push(IpAddr::V4(Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr))));
                }
                libc::AF_INET6 => {
                    let sin6 = unsafe { &*(entry.ifa_addr as *const libc::sockaddr_in6) };
                    out.push(IpAddr::V6(Ipv6Addr::from(sin6.sin6_addr.s6_addr)));
                }
                _ => {}
            }
        }
        at = entry.ifa_next;
    }
    // SAFETY: the list getifaddrs gave, freed once, after its last use.
    unsafe { libc::freeifaddrs(list) };
    out
}

/// The capture set the maps' summary names, or None with a warning saying why there is none.
fn fitted_captures(maps: &std::path::Path) -> Option<PathBuf> {
    let summary = match Summary::read(maps) {
        Ok(summary) => summary,
        Err(e) => {
            eprintln!("tson: warning: {e}; showing the maps without their captures");
            return None;
        }
    };
    match summary.open_captures(maps) {
        Ok(CapturesFound::Found(_)) => Some(summary.captures_dir(maps)),
        Ok(CapturesFound::Missing(why)) => {
            eprintln!("tson: warning: {why}; showing the maps without their captures (--captures names them)");
            None
        }
        Err(e) => {
            eprintln!("tson: warning: {e}; showing the maps without their captures");
            None
        }
    }
}
