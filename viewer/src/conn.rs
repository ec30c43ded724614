//! Connections that cannot be held open for nothing. Each connection has one bound, `timeout`:
//! from the moment it is accepted, and again from the last byte of each response written to it,
//! the client has that long to complete its next request head, or the connection is closed — which
//! cuts a client that sends a head slowly (slow loris), one that sends nothing, and an idle
//! keep-alive connection alike. A response being written restarts the bound with every write that
//! gets through, so a slow reader is served however long it takes, but a write that the client
//! leaves unread for `timeout` closes the connection.
//!
//! The server (hyper, under axum) parses requests; it is told nothing of this. The middleware
//! [`track`] marks each request on its [`Connection`] (found through axum's connect info) from its
//! head to the handing over of its response body; a watchdog task per connection waits out the
//! bound while none is in flight, then expires the connection and wakes it, and the socket hyper
//! reads, a [`TimedStream`], fails its reads from then on with `TimedOut`, which closes it. The
//! stream's writes have their own timer, for hyper does not read while it writes a response with
//! the next request already in hand.

use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};
use std::time::Duration;

use axum::body::Body;
use axum::extract::connect_info::{ConnectInfo, Connected};
use axum::extract::Request;
use axum::middleware::Next;
use axum::response::Response;
use axum::serve::{IncomingStream, Listener};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Notify;
use tokio::time::{sleep, sleep_until, Instant, Sleep};

/// Where a connection stands.
#[derive(Debug)]
struct Phase {
    /// Requests whose head has come and whose response body has not yet been handed over.
    in_flight: usize,
    /// The last time a response body was handed over or a write got through.
    since: Instant,
    /// The bound has passed with nothing in flight: every read fails from now on.
    expired: bool,
    /// The socket is gone (and the watchdog may stop).
    gone: bool,
    /// The connection's task, as it last waited to read.
    reader: Option<Waker>,
}

#[derive(Debug)]
struct Shared {
    phase: Mutex<Phase>,
    /// Something the watchdog waits on changed: a request finished or the socket is gone.
    changed: Notify,
}

/// One connection's state, shared by its socket, its watchdog and its requests.
#[derive(Clone, Debug)]
pub struct Connection(Arc<Shared>);

impl Connection {
    fn new() -> Connection {
        let phase = Phase { in_flight: 0, since: Instant::now(), expired: false, gone: false, reader: None };
        Connection(Arc::new(Shared { phase: Mutex::new(phase), changed: Notify::new() }))
    }

    fn phase(&self) -> std::sync::MutexGuard<'_, Phase> {
        self.0.phase.lock().expect("connection")
    }

    /// Marks a request in flight until the last clone of what it returns is dropped.
    fn begin(&self) -> Arc<Finish> {
        self.phase().in_flight += 1;
        Arc::new(Finish(self.clone()))
    }

    /// Waits out the bound, again and again while requests come, and expires the connection (or
    /// returns when it is gone).
    async fn watch(self, timeout: Duration) {
        loop {
            let (deadline, gone) = {
                let phase = self.phase();
                ((phase.in_flight == 0).then(|| phase.since + timeout), phase.gone)
            };
            match deadline {
                _ if gone => return,
                None => self.0.changed.notified().await,
                Some(deadline) if Instant::now() >= deadline => {
                    let mut phase = self.phase();
                    phase.expired = true;
                    if let Some(reader) = phase.reader.take() {
                        reader.wake();
                    }
                    return;
                }
                Some(deadline) => {
                    tokio::select! {
                        () = sleep_until(deadline) => {}
                        () = self.0.changed.notified() => {}
                    }
                }
            }
        }
    }
}

struct Finish(Connection);

impl Drop for Finish {
    fn drop(&mut self) {
        let mut phase = self.0.phase();
        phase.in_flight -= 1;
        phase.since = Instant::now();
        drop(phase);
        self.0 .0.changed.notify_one();
    }
}

impl Connected<IncomingStream<'_, TimedListener>> for Connection {
    fn connect_info(stream: IncomingStream<'_, TimedListener>) -> Connection {
        stream.io().connection.clone()
    }
}

/// Marks the request in flight on its connection until its response body has been handed over
/// (the body, wrapped in a response that carries the mark, is dropped by hyper once it has taken
/// it). Requests that come without a connection (tests driving the router directly) pass as they
/// are.
pub async fn track(request: Request, next: Next) -> Response {
    let Some(in_flight) = request.extensions().get::<ConnectInfo<Connection>>().map(|c| c.0.begin()) else {
        return next.run(request).await;
    };
    next.run(request).await.map(|body| {
        let mut carrier = axum::http::Response::new(body);
        carrier.extensions_mut().insert(in_flight);
        Body::new(carrier)
    })
}

fn timed_out(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::TimedOut, what.to_string())
}

/// A TCP stream whose reads fail once its connection has expired, and whose writes fail when the
/// client has read nothing for `timeout`.
pub struct TimedStream {
    io: TcpStream,
    connection: Connection,
    timeout: Duration,
    write_timer: Option<Pin<Box<Sleep>>>,
}

impl TimedStream {
    /// `poll` as it came, unless it is still pending after `timeout` of such polls in a row.
    fn stall<T>(&mut self, cx: &mut Context<'_>, poll: Poll<io::Result<T>>) -> Poll<io::Result<T>> {
        if poll.is_ready() {
            self.write_timer = None;
            return poll;
        }
        let timer = self.write_timer.get_or_insert_with(|| Box::pin(sleep(self.timeout)));
        match timer.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(Err(timed_out("the client read nothing of the response"))),
            Poll::Pending => Poll::Pending,
        }
    }

    /// A write of `poll`, which restarts the connection's bound where it wrote anything: the
    /// client has the bound to send its next request from the end of the last response.
    fn wrote(&mut self, cx: &mut Context<'_>, poll: Poll<io::Result<usize>>) -> Poll<io::Result<usize>> {
        if matches!(poll, Poll::Ready(Ok(n)) if n > 0) {
            self.connection.phase().since = Instant::now();
        }
        self.stall(cx, poll)
    }
}

impl Drop for TimedStream {
    fn drop(&mut self) {
        self.connection.phase().gone = true;
        self.connection.0.changed.notify_one();
    }
}

impl AsyncRead for TimedStream {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        let expired = || Poll::Ready(Err(timed_out("no complete request head in time")));
        if self.connection.phase().expired {
            return expired();
        }
        let poll = Pin::new(&mut self.io).poll_read(cx, buf);
        if poll.is_pending() {
            // Under the lock the watchdog expires the connection with, so that it either wakes
            // this waker or has expired the connection already.
            let mut phase = self.connection.phase();
            if phase.expired {
                return expired();
            }
            if !phase.reader.as_ref().is_some_and(|w| w.will_wake(cx.waker())) {
                phase.reader = Some(cx.waker().clone());
            }
        }
        poll
    }
}

impl AsyncWrite for TimedStream {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        let poll = Pin::new(&mut self.io).poll_write(cx, buf);
        self.wrote(cx, poll)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let poll = Pin::new(&mut self.io).poll_write_vectored(cx, bufs);
        self.wrote(cx, poll)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let poll = Pin::new(&mut self.io).poll_flush(cx);
        self.stall(cx, poll)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let poll = Pin::new(&mut self.io).poll_shutdown(cx);
        self.stall(cx, poll)
    }
}

/// A TCP listener whose connections are [`TimedStream`]s.
pub struct TimedListener {
    pub listener: TcpListener,
    pub timeout: Duration,
}

impl Listener for TimedListener {
    type Io = TimedStream;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (TimedStream, SocketAddr) {
        loop {
            match self.listener.accept().await {
                Ok((io, addr)) => {
                    let connection = Connection::new();
                    tokio::spawn(connection.clone().watch(self.timeout));
                    return (TimedStream { io, connection, timeout: self.timeout, write_timer: None }, addr);
                }
                // A connection that failed before it was accepted is the client's affair; anything
                // else (out of file descriptors) is waited out, as axum's own listener does.
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::ConnectionRefused
                            | io::ErrorKind::ConnectionAborted
                            | io::ErrorKind::ConnectionReset
                    ) => {}
                Err(_) => tokio::time::sleep(Duration::from_secs(1)).await,
            }
        }
    }

    fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }
}
