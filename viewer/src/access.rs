//! Who may ask the server, checked on every request before it is routed. A request target in
//! absolute form (`GET http://host/…`) and a request without exactly one Host header are refused
//! (400): either would let a request name one host to the check and another to whatever reads it.
//! Then, on a loopback bind, the Host must be a loopback name or address (403 otherwise), which
//! defeats DNS rebinding; on any other bind the Host legitimately names the machine, so every path
//! must instead begin with the server's random token (`/TOKEN/…`, 403 otherwise), which is
//! stripped before routing. The page names everything relative to itself, so its modules and its
//! fetches carry the prefix without knowing it.

use std::io::Read;
use std::net::IpAddr;

use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode, Uri};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// How requests are admitted: by their Host (a loopback bind) or by the token in their path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Access {
    Loopback,
    Token(String),
}

impl Access {
    /// Loopback for a loopback address; otherwise a fresh token.
    pub fn for_bind(bind: IpAddr) -> Result<Access, String> {
        if bind.is_loopback() {
            Ok(Access::Loopback)
        } else {
            new_token().map(Access::Token)
        }
    }

    pub fn token(&self) -> Option<&str> {
        match self {
            Access::Loopback => None,
            Access::Token(token) => Some(token),
        }
    }
}

/// 192 bits from the OS's randomness, base64url (32 characters, no padding): safe in a path.
pub fn new_token() -> Result<String, String> {
    let mut bytes = [0u8; 24];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| format!("cannot read the OS's randomness (/dev/urandom) for the access token: {e}"))?;
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    let mut out = String::with_capacity(32);
    for chunk in bytes.chunks(3) {
        let n = u32::from(chunk[0]) << 16 | u32::from(chunk[1]) << 8 | u32::from(chunk[2]);
        for shift in [18, 12, 6, 0] {
            out.push(char::from(ALPHABET[(n >> shift & 63) as usize]));
        }
    }
    Ok(out)
}

/// Loopback names and addresses, with or without a port.
pub fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, port)| if port.chars().all(|c| c.is_ascii_digit()) { h } else { host })
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Equal, in a time that does not depend on where they differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn refuse(status: StatusCode, why: String) -> Response {
    (status, why + "\n").into_response()
}

/// Admits the request (with the token stripped from its path) or says why not.
pub fn admit(access: &Access, request: &mut Request) -> Result<(), Response> {
    if request.uri().scheme().is_some() || request.uri().authority().is_some() {
        return Err(refuse(StatusCode::BAD_REQUEST, "a request target in absolute form is refused".into()));
    }
    let hosts: Vec<&HeaderValue> = request.headers().get_all(header::HOST).iter().collect();
    let [host] = hosts[..] else {
        return Err(refuse(
            StatusCode::BAD_REQUEST,
            format!("a request needs exactly one Host header; this one has {}", hosts.len()),
        ));
    };
    let host = host.to_str().unwrap_or("");
    let token = match access {
        Access::Loopback if is_loopback_host(host) => return Ok(()),
        Access::Loopback => {
            return Err(refuse(StatusCode::FORBIDDEN, format!("Host `{host}` is not a loopback name or address")))
        }
        Access::Token(token) => token,
    };
    let path = request.uri().path();
    let after = &path[1.min(path.len())..];
    let (first, rest) = after.find('/').map_or((after, None), |at| (&after[..at], Some(&after[at..])));
    if !same(first.as_bytes(), token.as_bytes()) {
        return Err(refuse(StatusCode::FORBIDDEN, "this server answers only URLs with its token".into()));
    }
    let query = request.uri().query().map(|q| format!("?{q}")).unwrap_or_default();
    let Some(rest) = rest else {
        // `/TOKEN` alone: the page's relative names need the directory form.
        let to = format!("/{token}/{query}");
        return Err((StatusCode::PERMANENT_REDIRECT, [(header::LOCATION, to)]).into_response());
    };
    *request.uri_mut() = format!("{rest}{query}")
        .parse::<Uri>()
        .map_err(|e| refuse(StatusCode::BAD_REQUEST, format!("bad request target: {e}")))?;
    Ok(())
}

/// The check as middleware, around the whole router so that the token is stripped before routing.
pub async fn check(State(access): State<std::sync::Arc<Access>>, mut request: Request, next: Next) -> Response {
    match admit(&access, &mut request) {
        Ok(()) => next.run(request).await,
        Err(refusal) => refusal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts() {
        for h in [
            "localhost",
            "localhost:8080",
            "127.0.0.1",
            "127.0.0.1:9",
            "127.5.6.7:80",
            "[::1]:8080",
            "[::1]",
            "LOCALHOST:1",
        ] {
            assert!(is_loopback_host(h), "{h}");
        }
        for h in ["", "evil.com", "evil.com:8080", "localhost.evil.com", "10.0.0.1:80", "[::2]:80", "127.0.0.1.nip.io"]
        {
            assert!(!is_loopback_host(h), "{h}");
        }
    }

    #[test]
    fn tokens_are_fresh_and_url_safe() {
        let (a, b) = (new_token().unwrap(), new_token().unwrap());
        assert_ne!(a, b);
        for t in [&a, &b] {
            assert_eq!(t.len(), 32, "{t}");
            assert!(t.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'-' || c == b'_'), "{t}");
        }
    }

    fn request(target: &str, hosts: &[&str]) -> Request {
        let mut r = Request::builder().uri(target);
        for h in hosts {
            r = r.header(header::HOST, *h);
        }
        r.body(axum::body::Body::empty()).unwrap()
    }

    fn status(access: &Access, target: &str, hosts: &[&str]) -> Result<String, StatusCode> {
        let mut r = request(target, hosts);
        admit(access, &mut r).map(|()| r.uri().to_string()).map_err(|refusal| refusal.status())
    }

    #[test]
    fn admission() {
        let loopback = Access::Loopback;
        assert_eq!(status(&loopback, "/api/info", &["127.0.0.1:1"]), Ok("/api/info".into()));
        assert_eq!(status(&loopback, "/", &["evil.com"]), Err(StatusCode::FORBIDDEN));
        assert_eq!(status(&loopback, "/", &["127.0.0.1", "evil.com"]), Err(StatusCode::BAD_REQUEST));
        assert_eq!(status(&loopback, "/", &[]), Err(StatusCode::BAD_REQUEST));
        assert_eq!(status(&loopback, "http://evil.com/", &["127.0.0.1"]), Err(StatusCode::BAD_REQUEST));
        let token = Access::Token("abc_-9".into());
        assert_eq!(status(&token, "/abc_-9/api/info?x=1", &["evil.com"]), Ok("/api/info?x=1".into()));
        assert_eq!(status(&token, "/abc_-9/", &["10.0.0.1:80"]), Ok("/".into()));
        assert_eq!(status(&token, "/abc_-9", &["h"]), Err(StatusCode::PERMANENT_REDIRECT));
        for target in ["/", "/api/info", "/abc_-8/", "/abc_-9x/", "/abc_-/", "/ABC_-9/"] {
            assert_eq!(status(&token, target, &["127.0.0.1"]), Err(StatusCode::FORBIDDEN), "{target}");
        }
        assert_eq!(status(&token, "/abc_-9/", &["a", "b"]), Err(StatusCode::BAD_REQUEST));
    }
}
