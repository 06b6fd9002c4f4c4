//! The TCP server under load (`rtqmdp_serve::listen`), on the return task: a flood of
//! clients within and over the cap, clients that stall mid-line or never read their replies,
//! large requests; a well-behaved client is still answered correctly and quickly, and the
//! server's threads and memory stay bounded. The tests run one at a time (they read the
//! process's thread count and resident memory).

use rtqmdp_serve::listen::{Event, ListenLimits, ListenStats, Observer, Server, ServerHandle};
use rtqmdp_serve::server::{KEEP_LINE_BYTES, MIN_PARTICLE_BYTES};
use rtqmdp_serve::{DecisionPolicy, ServeOptions, serve, serve_with};
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

fn return_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("rtqmdp-load-test-{}", std::process::id()));
        rtqmdp_serve::solve::solve_for_test("return", &dir).unwrap();
        dir
    })
}

/// One test at a time: they measure the whole process.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// A field of `/proc/self/status` (`Threads`, `VmRSS` in kB), where there is one.
fn status(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// A request of `n` particles around (x mm, y mm, θ deg), one line with its newline.
fn request(n: usize, x: f64, y: f64, t: f64) -> String {
    let particles: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let f = i as f64 / n as f64 - 0.5;
            [x + 300.0 * f, y - 200.0 * f, t + 20.0 * f]
        })
        .collect();
    let mut s = serde_json::json!({ "particles": particles, "units": "mm-deg" }).to_string();
    s.push('\n');
    s
}

fn without_time(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        o.remove("elapsed_us");
    }
    v
}

/// The replies `serve` gives to `lines` (the reference: request k is decision k).
fn reference(policy: &DecisionPolicy, lines: &str) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    serve(&mut policy.fork().unwrap(), &mut lines.as_bytes(), &mut out).unwrap();
    String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| without_time(serde_json::from_str(l).unwrap()))
        .collect()
}

/// A running server and the thread running it.
struct Running {
    handle: ServerHandle,
    addr: SocketAddr,
    thread: JoinHandle<Result<ListenStats, rtqmdp_serve::ServeError>>,
    events: Arc<Mutex<Vec<String>>>,
}

fn start(policy: &DecisionPolicy, limits: ListenLimits) -> Running {
    let events = Arc::new(Mutex::new(Vec::new()));
    let log = events.clone();
    let observer: Arc<dyn Observer> =
        Arc::new(move |e: &Event<'_>| log.lock().unwrap().push(e.to_string()));
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let server = Server::start(policy, listener, &limits, observer).unwrap();
    assert_eq!(server.max_connections(), limits.max_connections);
    let handle = server.handle();
    let addr = server.local_addr();
    let thread = std::thread::spawn(move || server.run());
    Running {
        handle,
        addr,
        thread,
        events,
    }
}

impl Running {
    /// Stops the server; its counts (the run thread must not have panicked).
    fn stop(self) -> ListenStats {
        self.handle.stop();
        self.thread
            .join()
            .expect("the server thread does not panic")
            .unwrap()
    }

    /// Waits until `f` holds of the counts (at most `within`).
    fn wait_for(&self, within: Duration, f: impl Fn(&ListenStats) -> bool) -> ListenStats {
        let t0 = Instant::now();
        loop {
            let s = self.handle.stats();
            if f(&s) {
                return s;
            }
            assert!(t0.elapsed() < within, "timed out waiting: {s:?}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Reads one line with a timeout.
fn read_line(r: &mut BufReader<TcpStream>, timeout: Duration) -> std::io::Result<String> {
    r.get_ref().set_read_timeout(Some(timeout))?;
    let mut l = String::new();
    r.read_line(&mut l)?;
    Ok(l)
}

#[test]
fn a_flood_within_and_over_the_cap_leaves_a_good_client_served_and_the_server_bounded() {
    let _one = one_at_a_time();
    let policy = DecisionPolicy::open(return_dir()).unwrap();
    let cap = 48;
    let idle = Duration::from_millis(1500);
    let limits = ListenLimits {
        max_connections: cap,
        max_line_bytes: 1 << 20,
        in_flight_bytes: 4 << 20,
        idle_timeout: idle,
        write_timeout: Duration::from_secs(1),
        ..ListenLimits::default()
    };
    let threads0 = status("Threads");
    let server = start(&policy, limits);
    // the workers are made at start, not per connection
    let threads_started = status("Threads");
    if let (Some(a), Some(b)) = (threads0, threads_started) {
        assert!(b <= a + cap as u64 + 2, "{a} → {b} threads at start");
    }

    // the good client: 60 requests, each answered as `serve` answers it
    let lines: String = (0..60)
        .map(|i| request(100, -2000.0 + 40.0 * i as f64, 1000.0, 30.0))
        .collect();
    let expected = reference(&policy, &lines);
    let addr = server.addr;
    let good = std::thread::spawn(move || {
        let s = TcpStream::connect(addr).unwrap();
        let mut w = s.try_clone().unwrap();
        let mut r = BufReader::new(s);
        let mut rtt = Vec::new();
        let mut got = Vec::new();
        for l in lines.lines() {
            let t = Instant::now();
            w.write_all(format!("{l}\n").as_bytes()).unwrap();
            let reply = read_line(&mut r, Duration::from_secs(10)).unwrap();
            rtt.push(t.elapsed());
            got.push(without_time(serde_json::from_str(&reply).unwrap()));
            std::thread::sleep(Duration::from_millis(25));
        }
        (got, rtt)
    });
    server.wait_for(Duration::from_secs(10), |s| s.accepted == 1);

    // the rest of the cap: clients that send half a line and stall, and clients that send
    // requests without ever reading a reply
    let half = &request(50, 0.0, 0.0, 0.0)[..300];
    let mut stalled = Vec::new();
    let never_read = 2;
    for _ in 0..cap - 1 - never_read {
        let mut s = TcpStream::connect(addr).unwrap();
        s.write_all(half.as_bytes()).unwrap();
        stalled.push((Instant::now(), s));
    }
    let pipelined: Arc<String> = Arc::new(
        (0..100_000)
            .map(|_| request(1, -2000.0, 1000.0, 30.0))
            .collect(),
    );
    let writers: Vec<_> = (0..never_read)
        .map(|_| {
            let s = TcpStream::connect(addr).unwrap();
            let p = pipelined.clone();
            std::thread::spawn(move || {
                s.set_write_timeout(Some(Duration::from_secs(20))).unwrap();
                // fails once the server drops the connection
                let _ = (&s).write_all(p.as_bytes());
                s
            })
        })
        .collect();
    server.wait_for(Duration::from_secs(10), |s| s.accepted == cap as u64);

    // over the cap: every one gets the refusal line and is closed
    let over = 250;
    let mut peak_threads = 0;
    for i in 0..over {
        let s = TcpStream::connect(addr).unwrap();
        let mut r = BufReader::new(s);
        let l = read_line(&mut r, Duration::from_secs(10)).unwrap();
        let v: serde_json::Value = serde_json::from_str(&l).unwrap();
        let e = v["error"].as_str().unwrap();
        assert!(
            e.starts_with("server: busy") && e.contains(&format!("at most {cap} connections")),
            "{e}"
        );
        assert_eq!(read_line(&mut r, Duration::from_secs(10)).unwrap(), "");
        if i % 50 == 0 {
            peak_threads = peak_threads.max(status("Threads").unwrap_or(0));
        }
    }
    let s = server.handle.stats();
    assert_eq!(s.refused, over as u64);
    assert_eq!(s.accepted, cap as u64);

    // the stalled clients are told they were idle and closed after the idle timeout
    for (t, s) in stalled {
        let mut r = BufReader::new(s);
        let l = read_line(&mut r, Duration::from_secs(10)).unwrap();
        assert!(l.contains("server: idle"), "{l}");
        assert!(t.elapsed() >= idle - Duration::from_millis(100));
        assert_eq!(read_line(&mut r, Duration::from_secs(10)).unwrap(), "");
    }
    for w in writers {
        w.join().unwrap();
    }
    let (got, mut rtt) = good.join().unwrap();
    assert_eq!(
        got, expected,
        "the good client's replies are those of serve"
    );
    rtt.sort();
    let (p50, max) = (rtt[rtt.len() / 2], *rtt.last().unwrap());
    eprintln!("good client's round trips during the flood: p50 {p50:?}, max {max:?}");
    assert!(p50 < Duration::from_millis(200), "p50 {p50:?}");
    assert!(max < Duration::from_secs(3), "max {max:?}");
    let s = server.wait_for(Duration::from_secs(20), |s| s.active == 0);
    assert_eq!(s.idle_timeouts, (cap - 1 - never_read) as u64);
    assert_eq!(s.write_failures, never_read as u64, "{s:?}");
    assert_eq!(s.panics, 0);
    assert_eq!(s.in_flight_bytes, 0);
    if let (Some(a), true) = (threads0, peak_threads > 0) {
        // workers, the run thread, this test's client threads; a thread per connection
        // would be 300
        assert!(
            peak_threads <= a + cap as u64 + never_read as u64 + 8,
            "{a} → {peak_threads} threads"
        );
    }
    let events = server.events.lock().unwrap().clone();
    // refusals are reported at most about once a second, with their count
    let refusal_reports = events.iter().filter(|e| e.starts_with("refused")).count();
    assert!((1..=10).contains(&refusal_reports), "{events:?}");
    let stats = server.stop();
    assert_eq!(stats.panics, 0);
    // the workers have finished
    if let (Some(a), Some(b)) = (threads0, status("Threads")) {
        assert!(b <= a + 2, "{a} → {b} threads after stopping");
    }
}

#[test]
fn a_large_request_gives_its_buffers_back() {
    let _one = one_at_a_time();
    let mut policy = DecisionPolicy::open(return_dir()).unwrap();
    let keep = KEEP_LINE_BYTES / MIN_PARTICLE_BYTES;
    let big = request(200_000, -2000.0, 1000.0, 30.0);
    let small = request(100, -2000.0, 1000.0, 30.0);
    // without shrinking, the buffers keep the large request's size
    let r: rtqmdp_serve::Request = rtqmdp_serve::Request::parse(big.trim_end().as_bytes()).unwrap();
    let before = policy.decide_at(&r.view(), 0).unwrap();
    assert!(policy.buffer_capacity() >= 200_000);
    policy.shrink_to(keep);
    assert!(
        policy.buffer_capacity() <= keep,
        "{}",
        policy.buffer_capacity()
    );
    // and decisions are unchanged by it
    let after = policy.decide_at(&r.view(), 0).unwrap();
    assert_eq!(
        (before.action, before.value.to_bits(), before.options.len()),
        (after.action, after.value.to_bits(), after.options.len())
    );
    policy.shrink_to(keep);
    // the server loop shrinks after a line longer than the kept size, before replying
    let lines = format!("{small}{big}{small}");
    let mut out = Vec::new();
    let stats = serve_with(
        &mut policy,
        &mut lines.as_bytes(),
        &mut out,
        &ServeOptions::default(),
    )
    .unwrap();
    assert_eq!(stats.decided, 3);
    assert!(
        policy.buffer_capacity() <= keep,
        "{}",
        policy.buffer_capacity()
    );
    let mut out = Vec::new();
    serve_with(
        &mut policy,
        &mut big.as_bytes(),
        &mut out,
        &ServeOptions::default(),
    )
    .unwrap();
    assert!(
        policy.buffer_capacity() <= keep,
        "{}",
        policy.buffer_capacity()
    );

    // over TCP: three clients send a large line at once; once they are answered and idle,
    // the resident memory is back near where it was
    let limits = ListenLimits {
        max_connections: 4,
        max_line_bytes: 32 << 20,
        in_flight_bytes: 96 << 20,
        ..ListenLimits::default()
    };
    let server = start(&policy, limits);
    let large = Arc::new(request(500_000, -2000.0, 1000.0, 30.0));
    assert!(large.len() > 10 << 20);
    let round = |line: &Arc<String>| {
        let clients: Vec<_> = (0..3)
            .map(|_| {
                let s = TcpStream::connect(server.addr).unwrap();
                let line = line.clone();
                std::thread::spawn(move || {
                    (&s).write_all(line.as_bytes()).unwrap();
                    let mut r = BufReader::new(s);
                    let l = read_line(&mut r, Duration::from_secs(60)).unwrap();
                    assert!(l.contains("\"action\""), "{}", &l[..l.len().min(200)]);
                    r
                })
            })
            .collect();
        clients
            .into_iter()
            .map(|c| c.join().unwrap())
            .collect::<Vec<_>>()
    };
    // warm: small requests on three connections
    drop(round(&Arc::new(small.clone())));
    server.wait_for(Duration::from_secs(10), |s| s.active == 0);
    let rss0 = status("VmRSS");
    let idle_clients = round(&large);
    // the three connections stay open, idle
    std::thread::sleep(Duration::from_millis(200));
    let rss1 = status("VmRSS");
    if let (Some(a), Some(b)) = (rss0, rss1) {
        eprintln!(
            "resident: {} MB before, {} MB after, idle",
            a >> 10,
            b >> 10
        );
        // the requests' buffers (about 110 MB a connection here) are not kept
        assert!(b < a + (64 << 10), "{a} kB → {b} kB");
    }
    drop(idle_clients);
    let stats = server.stop();
    assert_eq!(stats.decided, 6);
    assert_eq!(stats.panics, 0);
}

#[test]
fn a_line_over_the_budget_is_refused_and_the_connection_carries_on() {
    let _one = one_at_a_time();
    let policy = DecisionPolicy::open(return_dir()).unwrap();
    let limits = ListenLimits {
        max_connections: 4,
        max_line_bytes: 1 << 20,
        in_flight_bytes: 1 << 20,
        ..ListenLimits::default()
    };
    let server = start(&policy, limits);
    // about 800 KiB
    let mut n = 10_000;
    let mut line = request(n, -2000.0, 1000.0, 30.0);
    for _ in 0..3 {
        n = n * (800 << 10) / line.len();
        line = request(n, -2000.0, 1000.0, 30.0);
    }
    assert!(
        line.len() > 700 << 10 && line.len() < 1 << 20,
        "{}",
        line.len()
    );
    // client A holds most of the budget with an unfinished line
    let mut a = TcpStream::connect(server.addr).unwrap();
    let cut = line.len() - 100;
    a.write_all(&line.as_bytes()[..cut]).unwrap();
    server.wait_for(Duration::from_secs(10), |s| {
        s.in_flight_bytes == cut - KEEP_LINE_BYTES
    });
    // B's line does not fit: an error, and B carries on
    let b = TcpStream::connect(server.addr).unwrap();
    let mut rb = BufReader::new(b.try_clone().unwrap());
    (&b).write_all(line.as_bytes()).unwrap();
    let l = read_line(&mut rb, Duration::from_secs(10)).unwrap();
    assert!(
        l.contains("server: busy") && l.contains("bytes of requests"),
        "{l}"
    );
    // a small request needs no budget
    let small = request(100, -2000.0, 1000.0, 30.0);
    (&b).write_all(small.as_bytes()).unwrap();
    let l = read_line(&mut rb, Duration::from_secs(10)).unwrap();
    assert!(l.contains("\"action\""), "{l}");
    // A finishes its line and is answered; then B's line fits
    a.write_all(&line.as_bytes()[cut..]).unwrap();
    let mut ra = BufReader::new(a);
    let l = read_line(&mut ra, Duration::from_secs(10)).unwrap();
    assert!(l.contains("\"action\""), "{}", &l[..l.len().min(200)]);
    server.wait_for(Duration::from_secs(10), |s| s.in_flight_bytes == 0);
    (&b).write_all(line.as_bytes()).unwrap();
    let l = read_line(&mut rb, Duration::from_secs(10)).unwrap();
    assert!(l.contains("\"action\""), "{}", &l[..l.len().min(200)]);
    // request 2 of B is decision 2, whatever the refusal before it
    let expected = reference(&policy, &format!("{small}{small}{line}"));
    let got = without_time(serde_json::from_str(&l).unwrap());
    assert_eq!(got, expected[2]);
    drop((ra, rb, b));
    // three such lines at once with room for one: the first to take from the budget is
    // served (it waits for the others to give theirs back), the others are refused
    let line = Arc::new(line);
    let clients: Vec<_> = (0..3)
        .map(|_| {
            let s = TcpStream::connect(server.addr).unwrap();
            let line = line.clone();
            std::thread::spawn(move || {
                (&s).write_all(line.as_bytes()).unwrap();
                let mut r = BufReader::new(s);
                let l = read_line(&mut r, Duration::from_secs(30)).unwrap();
                r.get_ref().shutdown(std::net::Shutdown::Write).unwrap();
                assert_eq!(read_line(&mut r, Duration::from_secs(30)).unwrap(), "");
                l.contains("\"action\"")
            })
        })
        .collect();
    let decided = clients
        .into_iter()
        .map(|c| c.join().unwrap())
        .filter(|&d| d)
        .count();
    assert!(decided >= 1, "none of three large lines was served");
    // a long blank line (no request, no reply) gives its budget back too
    let c = TcpStream::connect(server.addr).unwrap();
    let mut rc = BufReader::new(c.try_clone().unwrap());
    (&c).write_all(&vec![b' '; 900 << 10]).unwrap();
    (&c).write_all(b"\n").unwrap();
    (&c).write_all(small.as_bytes()).unwrap();
    let l = read_line(&mut rc, Duration::from_secs(10)).unwrap();
    assert_eq!(without_time(serde_json::from_str(&l).unwrap()), expected[0]);
    server.wait_for(Duration::from_secs(10), |s| s.in_flight_bytes == 0);
    drop((rc, c));
    let stats = server.stop();
    assert_eq!(stats.panics, 0);
    assert_eq!(stats.in_flight_bytes, 0);
}
