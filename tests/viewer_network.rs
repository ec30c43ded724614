//! `tson view` as a user runs it, over real sockets. Bound to every interface, it warns on standard
//! error that the maps are served to the network, prints URLs that carry its token at addresses a
//! browser can open (never 0.0.0.0), and answers only requests with the token; on loopback it
//! stands 500 sockets open at once.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use tson_engine::maps::Maps;

/// How long a test waits for what should come long before.
const GIVE_UP: Duration = Duration::from_secs(30);

fn write_maps(dir: &Path) {
    let mut maps = Maps::new(4, 4);
    for (name, value) in [("sigma", 0.2), ("albedo", 0.5), ("k", 0.1)] {
        maps.push(name, vec![value; 16]);
    }
    maps.write_exr(&dir.join("maps.exr")).unwrap();
}

/// `tson view` running, with its standard output and error read line by line as they come.
struct View {
    child: Child,
    stdout: mpsc::Receiver<String>,
    stderr: mpsc::Receiver<String>,
}

impl View {
    fn start(maps: &Path, args: &[&str]) -> View {
        let mut child = Command::new(env!("CARGO_BIN_EXE_tson"))
            .arg("view")
            .arg(maps)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("run tson view");
        let lines = |from: Box<dyn Read + Send>| {
            let (send, receive) = mpsc::channel();
            std::thread::spawn(move || {
                for line in BufReader::new(from).lines() {
                    let Ok(line) = line else { break };
                    if send.send(line).is_err() {
                        break;
                    }
                }
            });
            receive
        };
        let stdout = lines(Box::new(child.stdout.take().unwrap()));
        let stderr = lines(Box::new(child.stderr.take().unwrap()));
        View { child, stdout, stderr }
    }

    /// The next line of standard output.
    fn line(&self) -> String {
        self.stdout.recv_timeout(GIVE_UP).expect("a line from tson view")
    }

    /// Stops it, and returns the rest of its standard output and all of its standard error.
    fn stop(mut self) -> (String, String) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
        (self.stdout.iter().collect::<Vec<_>>().join("\n"), self.stderr.iter().collect::<Vec<_>>().join("\n"))
    }
}

/// `http://HOST:PORT/PATH` as (the socket address, the path).
fn parse_url(url: &str) -> (SocketAddr, String) {
    let rest = url.strip_prefix("http://").unwrap_or_else(|| panic!("{url}"));
    let (authority, path) = rest.split_at(rest.find('/').unwrap_or_else(|| panic!("{url}")));
    (authority.parse().unwrap_or_else(|e| panic!("{url}: {e}")), path.to_string())
}

/// The URL of a line `tson viewer at URL (Ctrl-C to stop)` or `tson viewer also at URL`.
fn url_of(line: &str) -> String {
    let at = line.find("http://").unwrap_or_else(|| panic!("no URL in {line:?}"));
    line[at..].split_whitespace().next().unwrap().to_string()
}

/// The status code of `GET target` with `host` on a new connection to `addr`.
fn get(addr: SocketAddr, target: &str, host: &str) -> u16 {
    let mut stream = TcpStream::connect_timeout(&addr, GIVE_UP).unwrap_or_else(|e| panic!("{addr}: {e}"));
    stream.set_read_timeout(Some(GIVE_UP)).unwrap();
    stream.write_all(format!("GET {target} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes()).unwrap();
    status(&mut stream)
}

fn status(stream: &mut TcpStream) -> u16 {
    let mut line = Vec::new();
    let mut byte = [0u8];
    while !line.ends_with(b"\r\n") {
        assert_eq!(stream.read(&mut byte).unwrap(), 1, "closed after {:?}", String::from_utf8_lossy(&line));
        line.push(byte[0]);
    }
    let line = String::from_utf8(line).unwrap();
    line.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or_else(|| panic!("{line:?}"))
}

#[test]
fn every_interface_needs_the_token_of_the_printed_urls() {
    let dir = tempfile::tempdir().unwrap();
    write_maps(dir.path());
    let view = View::start(dir.path(), &["--bind", "0.0.0.0", "--port", "0"]);
    let first = view.line();
    assert!(first.starts_with("tson viewer at http://"), "{first}");
    let (addr, path) = parse_url(&url_of(&first));
    let token = path.trim_matches('/').to_string();
    assert!(
        token.len() >= 22 && token.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'-' || c == b'_'),
        "no token in {first}"
    );
    assert_eq!(path, format!("/{token}/"));
    // (After the warning that the maps have no captures, this folder having no summary.)
    let warning = std::iter::from_fn(|| view.stderr.recv_timeout(GIVE_UP).ok())
        .find(|l| l.contains("serves the maps to the network"))
        .expect("a warning that the maps are served to the network");
    assert!(warning.starts_with("tson: warning: "), "{warning}");
    // On 127.0.0.1, as on the machine's own addresses: nothing without the token, whatever the Host.
    let loopback = SocketAddr::new([127, 0, 0, 1].into(), addr.port());
    for target in ["/", "/index.html", "/viewer.js", "/api/info", "/shaders/oren_nayar.wgsl", "/xyz/"] {
        assert_eq!(get(loopback, target, "127.0.0.1"), 403, "{target}");
        assert_eq!(get(loopback, target, &addr.to_string()), 403, "{target}");
    }
    for target in ["", "viewer.js", "api/info", "api/texels", "shaders/oren_nayar.wgsl"] {
        assert_eq!(get(loopback, &format!("/{token}/{target}"), &addr.to_string()), 200, "{target}");
    }
    // The printed URL opens as it is.
    assert_eq!(get(addr, &path, &addr.to_string()), 200, "{first}");
    let (rest, stderr) = view.stop();
    let stdout = format!("{first}\n{rest}");
    assert!(!stdout.contains("0.0.0.0"), "{stdout}");
    for line in stdout.lines().filter(|l| l.contains("http://")) {
        let (at, p) = parse_url(&url_of(line));
        assert!(!at.ip().is_unspecified(), "{line}");
        assert_eq!(p, path, "{line}");
    }
    assert!(!stderr.contains("0.0.0.0:0"), "{stderr}");
}

#[test]
fn loopback_needs_no_token_and_stands_500_sockets() {
    let dir = tempfile::tempdir().unwrap();
    write_maps(dir.path());
    let view = View::start(dir.path(), &["--port", "0"]);
    let first = view.line();
    let (addr, path) = parse_url(&url_of(&first));
    assert!(addr.ip().is_loopback() && path == "/", "{first}");
    let mut sockets: Vec<TcpStream> = (0..500).map(|_| TcpStream::connect(addr).unwrap()).collect();
    for s in &mut sockets {
        s.set_read_timeout(Some(GIVE_UP)).unwrap();
        s.write_all(b"GET /api/info HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").unwrap();
    }
    for (i, s) in sockets.iter_mut().enumerate() {
        assert_eq!(status(s), 200, "socket {i}");
    }
    drop(sockets);
    assert_eq!(get(addr, "/", "localhost"), 200);
    assert_eq!(get(addr, "/", "evil.com"), 403);
    let (_, stderr) = view.stop();
    assert!(!stderr.contains("network"), "{stderr}");
}
