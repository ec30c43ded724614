//! The server over a real socket, as a client (or an attacker) meets it: the exact request bytes
//! written, the status line read back. Requests that name two hosts or an absolute target are
//! refused; connections that send nothing, send slowly, sit idle or stop reading are closed (under
//! a short bound set for the test); a bind that is not loopback answers only with its token.

use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use tson_engine::maps::Maps;
use tson_viewer::{serve, Access, Config, Serving, TIMEOUT};

/// The short bound of the tests that wait for it.
const SHORT: Duration = Duration::from_millis(300);
/// How long a test waits for what should come long before: a read that waits this long has failed.
const GIVE_UP: Duration = Duration::from_secs(20);

/// A maps folder of `size × size` texels, fresh for the test `name`.
fn maps(name: &str, size: usize) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("viewer-socket-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let n = size * size;
    let mut maps = Maps::new(size, size);
    maps.push("sigma", vec![0.2; n]);
    maps.push("albedo", vec![0.5; n]);
    maps.push("k", vec![0.1; n]);
    maps.write_exr(&dir.join("maps.exr")).unwrap();
    dir
}

/// A server on its own runtime, stopped when dropped.
struct Server {
    serving: Serving,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    fn start(name: &str, bind: IpAddr, timeout: Duration, size: usize) -> Server {
        let config = Config { maps: maps(name, size), captures: None, bind, port: 0, timeout };
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let (ready, serving) = mpsc::channel();
        let thread = std::thread::spawn(move || {
            let runtime = tokio::runtime::Runtime::new().unwrap();
            let served = runtime.block_on(serve(config, |s| ready.send(s.clone()).unwrap(), async {
                let _ = stopped.await;
            }));
            served.unwrap();
        });
        let serving = serving.recv_timeout(GIVE_UP).expect("the server is ready");
        Server { serving, stop: Some(stop), thread: Some(thread) }
    }

    fn loopback(name: &str, timeout: Duration) -> Server {
        Server::start(name, IpAddr::V4(Ipv4Addr::LOCALHOST), timeout, 4)
    }

    /// A connection to the server on 127.0.0.1, whatever it is bound to.
    fn connect(&self) -> TcpStream {
        let stream = TcpStream::connect(SocketAddr::new(Ipv4Addr::LOCALHOST.into(), self.serving.addr.port())).unwrap();
        stream.set_read_timeout(Some(GIVE_UP)).unwrap();
        stream
    }

    /// The status of the response to `request`, sent as it is on a new connection.
    fn status(&self, request: &str) -> u16 {
        let mut stream = self.connect();
        stream.write_all(request.as_bytes()).unwrap();
        status_line(&mut stream)
    }

    fn get(&self, target: &str, host: &str) -> u16 {
        self.status(&format!("GET {target} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"))
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.stop.take().unwrap().send(());
        // A test that failed leaves connections open, which a graceful stop would wait for.
        if !std::thread::panicking() {
            self.thread.take().unwrap().join().unwrap();
        }
    }
}

/// Reads up to the end of the status line and returns its code.
fn status_line(stream: &mut TcpStream) -> u16 {
    let mut line = Vec::new();
    let mut byte = [0u8];
    while !line.ends_with(b"\r\n") {
        assert_eq!(
            stream.read(&mut byte).expect("a status line"),
            1,
            "closed after {:?}",
            String::from_utf8_lossy(&line)
        );
        line.push(byte[0]);
    }
    let line = String::from_utf8(line).unwrap();
    line.split(' ').nth(1).and_then(|code| code.parse().ok()).unwrap_or_else(|| panic!("status line {line:?}"))
}

/// Reads one whole response (its head and its Content-Length of body) and returns its status.
fn response(stream: &mut TcpStream) -> u16 {
    let status = status_line(stream);
    let mut head = Vec::new();
    let mut byte = [0u8];
    while !head.ends_with(b"\r\n\r\n") && head != b"\r\n" {
        assert_eq!(stream.read(&mut byte).unwrap(), 1);
        head.push(byte[0]);
    }
    let head = String::from_utf8(head).unwrap().to_ascii_lowercase();
    let length: usize =
        head.lines().find_map(|l| l.strip_prefix("content-length:")).map_or(0, |v| v.trim().parse().unwrap());
    let mut body = vec![0u8; length];
    stream.read_exact(&mut body).unwrap();
    status
}

/// Whether the server closes the connection before GIVE_UP (whatever it sends first is read and
/// dropped).
fn closed_by_server(stream: &mut TcpStream) -> bool {
    let mut buf = [0u8; 65536];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted) => return true,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => return false,
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn two_host_headers_are_refused() {
    let server = Server::loopback("two-hosts", TIMEOUT);
    assert_eq!(server.get("/", "127.0.0.1"), 200);
    for hosts in
        ["Host: 127.0.0.1\r\nHost: evil.com", "Host: evil.com\r\nHost: 127.0.0.1", "Host: localhost\r\nHost: localhost"]
    {
        let request = format!("GET / HTTP/1.1\r\n{hosts}\r\nConnection: close\r\n\r\n");
        assert_eq!(server.status(&request), 400, "{hosts:?}");
    }
    assert_eq!(server.status("GET / HTTP/1.1\r\nConnection: close\r\n\r\n"), 400, "no Host");
}

#[test]
fn absolute_form_targets_are_refused() {
    let server = Server::loopback("absolute-form", TIMEOUT);
    for target in ["http://evil.com/", "http://evil.com/api/info", "http://127.0.0.1/", "https://localhost/api/info"] {
        assert_eq!(server.get(target, "127.0.0.1"), 400, "{target}");
    }
}

#[test]
fn foreign_hosts_and_traversal_are_still_refused() {
    let server = Server::loopback("refusals", TIMEOUT);
    for host in ["evil.com", "evil.com:80", "localhost.evil.com", "10.0.0.1", "127.0.0.1.nip.io"] {
        assert_eq!(server.get("/", host), 403, "{host}");
    }
    for target in
        ["/shaders/../Cargo.toml", "/shaders/%2e%2e%2fCargo.toml", "//etc/passwd", "/%2Fetc%2Fpasswd", "/nothere"]
    {
        assert_eq!(server.get(target, "127.0.0.1"), 404, "{target}");
    }
    for target in ["/", "/viewer.js", "/shaders/oren_nayar.wgsl", "/api/info", "/api/texels", "/api/layer/sigma"] {
        assert_eq!(server.get(target, "localhost"), 200, "{target}");
    }
}

#[test]
fn a_stalled_request_head_is_cut() {
    let server = Server::loopback("stalled-head", SHORT);
    let mut stream = server.connect();
    stream.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n").unwrap();
    assert!(closed_by_server(&mut stream), "half a request head held the connection open");
    // Nothing at all, likewise.
    let mut silent = server.connect();
    assert!(closed_by_server(&mut silent), "a silent connection stayed open");
}

#[test]
fn a_slow_loris_sender_is_cut() {
    let server = Server::loopback("slow-loris", SHORT);
    let mut stream = server.connect();
    stream.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").unwrap();
    // One byte of the head every 50 ms, a sixth of the bound: each arrives in time, the head never.
    let stop = Arc::new(AtomicBool::new(false));
    let mut writer = stream.try_clone().unwrap();
    let dribble = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) && writer.write_all(b"a").is_ok() {
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let closed = closed_by_server(&mut stream);
    stop.store(true, Ordering::Relaxed);
    dribble.join().unwrap();
    assert!(closed, "a head sent a byte at a time held the connection open");
}

#[test]
fn an_idle_keep_alive_connection_is_closed() {
    let server = Server::loopback("idle-keep-alive", SHORT);
    let mut stream = server.connect();
    stream.write_all(b"GET /api/info HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    assert_eq!(response(&mut stream), 200);
    assert!(closed_by_server(&mut stream), "an idle keep-alive connection stayed open");
}

#[test]
fn a_keep_alive_connection_idle_after_a_large_response_is_closed() {
    // 640 × 640 texels: 13 MB of /api/texels, written long after hyper has taken the body.
    let server = Server::start("idle-after-large", IpAddr::V4(Ipv4Addr::LOCALHOST), SHORT, 640);
    let mut stream = server.connect();
    stream.write_all(b"GET /api/texels HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    assert_eq!(response(&mut stream), 200);
    assert!(closed_by_server(&mut stream), "a keep-alive connection stayed open after a large response");
}

#[test]
fn a_keep_alive_connection_serves_request_after_request() {
    let server = Server::loopback("keep-alive", TIMEOUT);
    let mut stream = server.connect();
    for target in ["/", "/api/info", "/api/texels", "/shaders/oren_nayar.wgsl"] {
        stream.write_all(format!("GET {target} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").as_bytes()).unwrap();
        assert_eq!(response(&mut stream), 200, "{target}");
    }
}

/// Sends `requests` for /api/texels of 640 × 640 texels (13 MB each, more than the socket
/// buffers hold unread), reads nothing for well past the bound, then all there is: the connection
/// has been closed, short of the first response.
fn cut_when_not_read(name: &str, requests: usize) {
    let server = Server::start(name, IpAddr::V4(Ipv4Addr::LOCALHOST), SHORT, 640);
    let mut stream = server.connect();
    stream.write_all(b"GET /api/texels HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".repeat(requests).as_slice()).unwrap();
    std::thread::sleep(SHORT * 10);
    let mut got = Vec::new();
    let ended = match stream.read_to_end(&mut got) {
        Ok(_) => true,
        Err(e) => matches!(e.kind(), ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted),
    };
    assert!(ended, "the connection stayed open");
    assert!(
        got.len() < 640 * 640 * 32,
        "the whole response was sent to a client that did not read: {} bytes",
        got.len()
    );
}

#[test]
fn a_client_that_stops_reading_is_cut() {
    cut_when_not_read("stops-reading", 1);
}

/// With the next request already in hand, the server does not read while it writes: the write
/// itself gives up.
#[test]
fn a_pipelining_client_that_stops_reading_is_cut() {
    cut_when_not_read("pipelined-stops-reading", 2);
}

#[test]
fn a_slow_but_steady_reader_gets_the_whole_response() {
    // 13 MB read 64 KB at a time, every 10 ms: about 2 s in all, twice the bound, but never a
    // pause near it.
    let bound = Duration::from_secs(1);
    let server = Server::start("steady-reader", IpAddr::V4(Ipv4Addr::LOCALHOST), bound, 640);
    let mut stream = server.connect();
    stream.write_all(b"GET /api/texels HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").unwrap();
    let mut got = 0;
    let mut buf = vec![0u8; 65536];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) => panic!("after {got} bytes: {e}"),
        }
        if got >= 640 * 640 * 32 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(got >= 640 * 640 * 32, "the response was cut after {got} bytes");
}

#[test]
fn a_network_bind_answers_only_with_its_token() {
    let server = Server::start("token", IpAddr::V4(Ipv4Addr::UNSPECIFIED), TIMEOUT, 4);
    let Access::Token(token) = &server.serving.access else { panic!("no token on 0.0.0.0") };
    assert!(token.len() >= 22 && token.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'-' || c == b'_'), "{token}");
    // The page's URL carries the token, at an address a browser can open.
    let url = server.serving.url(IpAddr::V4(Ipv4Addr::new(192, 0, 2, 7)));
    assert_eq!(url, format!("http://192.0.2.7:{}/{token}/", server.serving.addr.port()));
    // Without the token, nothing, whatever the Host; with it, everything the page fetches, for
    // a Host that names the machine.
    let wrong = format!("/{}/", token.chars().rev().collect::<String>());
    for target in ["/", "/index.html", "/viewer.js", "/api/info", "/api/texels", "/shaders/oren_nayar.wgsl", &wrong] {
        for host in ["127.0.0.1", "192.0.2.7:8765", "evil.com"] {
            assert_eq!(server.get(target, host), 403, "{target} for {host}");
        }
    }
    for target in
        ["/", "/index.html", "/viewer.js", "/api/info", "/api/texels", "/api/layer/sigma", "/shaders/oren_nayar.wgsl"]
    {
        assert_eq!(server.get(&format!("/{token}{target}"), "192.0.2.7:8765"), 200, "{target}");
    }
    assert_eq!(server.get(&format!("/{token}"), "192.0.2.7"), 308);
    assert_eq!(server.get(&format!("/{token}/shaders/../Cargo.toml"), "192.0.2.7"), 404);
    assert_eq!(server.get(&format!("http://192.0.2.7/{token}/"), "192.0.2.7"), 400);
    let two = format!("GET /{token}/ HTTP/1.1\r\nHost: 192.0.2.7\r\nHost: evil.com\r\nConnection: close\r\n\r\n");
    assert_eq!(server.status(&two), 400);
}

#[test]
fn a_loopback_bind_has_no_token() {
    let server = Server::loopback("no-token", TIMEOUT);
    assert_eq!(server.serving.access, Access::Loopback);
    assert_eq!(server.serving.url(server.serving.addr.ip()), format!("http://{}/", server.serving.addr));
}
