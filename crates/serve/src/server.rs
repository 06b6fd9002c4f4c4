//! The JSON-lines server loop: read a request per line, write a reply per line, never stop
//! on a bad line.

use crate::error::{ServeError, bad};
use crate::policy::DecisionPolicy;
use crate::request::Request;
use std::collections::BTreeSet;
use std::io::{BufRead, Write};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Longest request line read (64 MiB, about two million particles); a longer line is
/// skipped to its end without being kept in memory and answered with an error.
pub const MAX_LINE_BYTES: usize = 64 << 20;

/// Lines up to this many bytes are served from buffers kept from one request to the next;
/// after a longer line the line buffer and the policy's buffers are shrunk back to this size
/// (and the particles such a line can hold), so that one large request does not keep its
/// memory. 64 KiB: a request of 1000 particles is about 30–60 kB.
pub const KEEP_LINE_BYTES: usize = 64 << 10;

/// The fewest bytes a particle takes in a request line (`[0,0,0],`): a line of `n` bytes
/// holds at most `n / 8` particles.
pub const MIN_PARTICLE_BYTES: usize = 8;

/// One line read by [`read_line_bounded`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    /// A complete line (in the buffer, without its newline).
    Complete,
    /// A line longer than the limit, of this many bytes (skipped; the buffer is empty).
    TooLong(usize),
    /// A line of this many bytes that could not be held now: the server's [`RequestBudget`]
    /// was in use by other requests, or the memory for it could not be had (skipped; the
    /// buffer is empty). Never returned by [`read_line_bounded`].
    OverBudget(usize),
    /// The end of the input.
    End,
}

/// A budget of request bytes held at once, shared by a server's connections: the bytes of
/// the request lines being read or decided, beyond the first [`ServeOptions::keep_bytes`] of
/// each (which every connection may hold without asking). What a request costs in memory
/// grows with its line (parsed particles, converted poses, the decision maker's scratch:
/// about 23 times the line at the shortest particle text), so bounding the lines held at
/// once bounds the memory of all requests in flight.
///
/// When the budget is used up, the line that started taking from it first (the oldest
/// holder) waits for the others to give theirs back (at most
/// [`ServeOptions::budget_wait`]); any other line that needs more is refused at once — read
/// to its end, dropped and answered with an error, the connection carrying on. So among
/// large lines arriving together the first one is served, instead of all of them running
/// out of budget half-way.
#[derive(Debug)]
pub struct RequestBudget {
    limit: usize,
    state: Mutex<BudgetState>,
    freed: Condvar,
}

/// What [`RequestBudget`] guards.
#[derive(Debug, Default)]
struct BudgetState {
    used: usize,
    next_ticket: u64,
    /// The tickets of the lines holding bytes (the smallest is the oldest holder).
    holders: BTreeSet<u64>,
}

impl RequestBudget {
    /// A budget of `limit` bytes, none in use.
    pub fn new(limit: usize) -> Self {
        Self {
            limit,
            state: Mutex::new(BudgetState::default()),
            freed: Condvar::new(),
        }
    }

    /// The limit \[bytes\].
    pub fn limit(&self) -> usize {
        self.limit
    }

    /// Bytes in use now.
    pub fn in_use(&self) -> usize {
        self.lock().used
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BudgetState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Takes `n` more bytes for the line holding `ticket` (given one with its first bytes):
    /// at once if they fit; the oldest holder waits up to `wait` for them; false otherwise.
    fn take(&self, ticket: &mut Option<u64>, n: usize, wait: Duration) -> bool {
        let mut s = self.lock();
        let deadline = Instant::now() + wait;
        loop {
            if s.used.checked_add(n).is_some_and(|t| t <= self.limit) {
                s.used += n;
                if ticket.is_none() {
                    let t = s.next_ticket;
                    s.next_ticket += 1;
                    s.holders.insert(t);
                    *ticket = Some(t);
                }
                return true;
            }
            let oldest = ticket.is_some() && s.holders.first() == ticket.as_ref();
            let now = Instant::now();
            if !oldest || now >= deadline {
                return false;
            }
            s = self
                .freed
                .wait_timeout(s, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// Gives back `n` bytes taken for the line holding `ticket` (all it holds).
    fn give(&self, ticket: &mut Option<u64>, n: usize) {
        let mut s = self.lock();
        s.used -= n;
        if let Some(t) = ticket.take() {
            s.holders.remove(&t);
        }
        drop(s);
        self.freed.notify_all();
    }
}

/// The bytes one connection holds of a [`RequestBudget`] (given back on drop).
struct Charge<'a> {
    budget: Option<&'a RequestBudget>,
    free: usize,
    held: usize,
    ticket: Option<u64>,
    wait: Duration,
    /// The last line refused was refused by the allocator, not the budget.
    out_of_memory: bool,
}

impl<'a> Charge<'a> {
    fn new(budget: Option<&'a RequestBudget>, free: usize, wait: Duration) -> Self {
        Self {
            budget,
            free,
            held: 0,
            ticket: None,
            wait,
            out_of_memory: false,
        }
    }

    /// Makes sure that a line of `total` bytes is covered; false if the budget refuses.
    fn cover(&mut self, total: usize) -> bool {
        let Some(b) = self.budget else {
            return true;
        };
        let need = total.saturating_sub(self.free);
        if need <= self.held {
            return true;
        }
        if b.take(&mut self.ticket, need - self.held, self.wait) {
            self.held = need;
            true
        } else {
            false
        }
    }

    /// Gives everything back.
    fn release(&mut self) {
        if let Some(b) = self.budget
            && self.held > 0
        {
            b.give(&mut self.ticket, self.held);
            self.held = 0;
        }
    }
}

impl Drop for Charge<'_> {
    fn drop(&mut self) {
        self.release();
    }
}

/// Reads one line into `buf` (cleared first), keeping at most `max` bytes: a longer line is
/// read to its end and dropped. Memory stays bounded by `max` plus the reader's buffer.
pub fn read_line_bounded<R: BufRead + ?Sized>(
    reader: &mut R,
    buf: &mut Vec<u8>,
    max: usize,
) -> std::io::Result<Line> {
    let mut charge = Charge::new(None, 0, Duration::ZERO);
    read_line_charged(reader, buf, max, &mut charge)
}

/// [`read_line_bounded`], the bytes of the line beyond `charge.free` covered by the budget
/// as they arrive and the buffer grown with `try_reserve`: a line the budget or the allocator
/// refuses is read to its end, dropped and reported as [`Line::OverBudget`].
fn read_line_charged<R: BufRead + ?Sized>(
    reader: &mut R,
    buf: &mut Vec<u8>,
    max: usize,
    charge: &mut Charge<'_>,
) -> std::io::Result<Line> {
    buf.clear();
    let mut total = 0usize;
    let mut any = false;
    let mut refused = false;
    let end = |total: usize, refused: bool| {
        if total > max {
            Line::TooLong(total)
        } else if refused {
            Line::OverBudget(total)
        } else {
            Line::Complete
        }
    };
    loop {
        let chunk = match reader.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok(if any { end(total, refused) } else { Line::End });
        }
        any = true;
        let (part, used, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (&chunk[..i], i + 1, true),
            None => (chunk, chunk.len(), false),
        };
        total = total.saturating_add(part.len());
        if total <= max && !refused {
            let covered = charge.cover(total);
            if covered && buf.try_reserve(part.len()).is_ok() {
                buf.extend_from_slice(part);
            } else {
                charge.out_of_memory = covered;
                refused = true;
                buf.clear();
                buf.shrink_to(max.min(KEEP_LINE_BYTES));
                charge.release();
            }
        } else if !buf.is_empty() {
            buf.clear();
            buf.shrink_to(max.min(1 << 20));
            charge.release();
        }
        reader.consume(used);
        if done {
            return Ok(end(total, refused));
        }
    }
}

/// How [`serve_with`] reads and keeps requests.
#[derive(Debug, Clone, Copy)]
pub struct ServeOptions<'a> {
    /// Longest request line kept \[bytes\]; a longer one is skipped and answered with an
    /// error.
    pub max_line_bytes: usize,
    /// Lines up to this size are served from buffers kept between requests (and need no
    /// budget); after a longer one the buffers are shrunk back to it \[bytes\].
    pub keep_bytes: usize,
    /// The budget of request bytes held at once, shared with other connections; `None`: no
    /// budget (only `max_line_bytes`).
    pub budget: Option<&'a RequestBudget>,
    /// How long the oldest line holding budget waits for more when it is used up (see
    /// [`RequestBudget`]).
    pub budget_wait: Duration,
}

impl Default for ServeOptions<'_> {
    /// What [`serve`] uses: lines up to [`MAX_LINE_BYTES`], buffers kept up to
    /// [`KEEP_LINE_BYTES`], no budget.
    fn default() -> Self {
        Self {
            max_line_bytes: MAX_LINE_BYTES,
            keep_bytes: KEEP_LINE_BYTES,
            budget: None,
            budget_wait: Duration::ZERO,
        }
    }
}

/// What [`serve`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeStats {
    /// Requests answered with a decision.
    pub decided: u64,
    /// Requests answered with an error.
    pub refused: u64,
}

/// The reply to one request line: a decision, or `{"error": "…"}` (as JSON, no newline).
/// Request `k` is decision `k` of the policy's seed ([`DecisionPolicy::decide_at`]).
pub fn reply_to_line(policy: &mut DecisionPolicy, line: &[u8], k: u64) -> (String, bool) {
    let result = Request::parse(line).and_then(|r| policy.decide_at(&r.view(), k));
    match result {
        Ok(reply) => match serde_json::to_string(&reply) {
            Ok(s) => (s, true),
            Err(e) => (error_json(&bad("reply", e.to_string())), false),
        },
        Err(e) => (error_json(&e), false),
    }
}

/// `{"error": "…"}` for `e`.
pub fn error_json(e: &ServeError) -> String {
    serde_json::json!({ "error": e.to_string() }).to_string()
}

/// Serves `policy` over a JSON-lines stream until the input ends: every non-blank line gets
/// one reply line, in order, flushed at once. Non-blank line `k` (from 0) is decision `k` of
/// the policy's seed, so the same seed and lines give the same replies, and a reply does not
/// depend on the lines before it. Blank lines are skipped. A line over [`MAX_LINE_BYTES`],
/// not UTF-8, not JSON or not a valid request gets `{"error": "…"}` and the server carries
/// on; only an I/O error on the streams ends it. [`serve_with`] with the default options.
pub fn serve<R: BufRead + ?Sized, W: Write + ?Sized>(
    policy: &mut DecisionPolicy,
    input: &mut R,
    output: &mut W,
) -> Result<ServeStats, ServeError> {
    serve_with(policy, input, output, &ServeOptions::default())
}

/// [`serve`] with the line limit, the kept buffers and the budget of `options`. After a line
/// longer than `options.keep_bytes`, the line buffer and the policy's buffers are shrunk
/// back before the reply is written (so a client that has its reply knows the memory is
/// given back); a line the budget cannot hold gets `{"error": "server: busy: …"}`.
pub fn serve_with<R: BufRead + ?Sized, W: Write + ?Sized>(
    policy: &mut DecisionPolicy,
    input: &mut R,
    output: &mut W,
    options: &ServeOptions<'_>,
) -> Result<ServeStats, ServeError> {
    let (stats, stop) = serve_loop(policy, input, output, options);
    match stop {
        None => Ok(stats),
        Some(Stop::Read(source)) => Err(ServeError::Io {
            what: "reading requests".into(),
            source,
        }),
        Some(Stop::Write(source)) => Err(ServeError::Io {
            what: "writing replies".into(),
            source,
        }),
    }
}

/// Why [`serve_loop`] stopped before the end of its input.
#[derive(Debug)]
pub(crate) enum Stop {
    /// Reading a request failed (a read timeout included).
    Read(std::io::Error),
    /// Writing a reply failed (a write timeout included).
    Write(std::io::Error),
}

/// The loop of [`serve_with`]: the requests served, and why it stopped (`None`: the input
/// ended).
pub(crate) fn serve_loop<R: BufRead + ?Sized, W: Write + ?Sized>(
    policy: &mut DecisionPolicy,
    input: &mut R,
    output: &mut W,
    options: &ServeOptions<'_>,
) -> (ServeStats, Option<Stop>) {
    let max = options.max_line_bytes;
    let keep = options.keep_bytes.min(max);
    let keep_particles = keep / MIN_PARTICLE_BYTES;
    let mut charge = Charge::new(options.budget, keep, options.budget_wait);
    let mut buf = Vec::new();
    let mut stats = ServeStats::default();
    let mut k = 0u64;
    loop {
        let line = match read_line_charged(input, &mut buf, max, &mut charge) {
            Ok(l) => l,
            Err(e) => return (stats, Some(Stop::Read(e))),
        };
        let reply = match line {
            Line::End => return (stats, None),
            Line::TooLong(n) => Some((
                error_json(&bad(
                    "request",
                    format!("a line of {n} bytes, longer than the limit of {max}"),
                )),
                false,
            )),
            Line::OverBudget(n) => Some((over_budget(n, &charge), false)),
            // a blank line gets no reply (and is no request)
            Line::Complete if buf.iter().all(u8::is_ascii_whitespace) => None,
            Line::Complete => Some(reply_to_line(policy, &buf, k)),
        };
        // give back what a large line took before replying
        if buf.capacity() > keep {
            buf.clear();
            buf.shrink_to(keep);
        }
        if policy.buffer_capacity() > keep_particles {
            policy.shrink_to(keep_particles);
            crate::listen::trim_heap();
        }
        charge.release();
        let Some((text, ok)) = reply else {
            continue;
        };
        k += 1;
        if ok {
            stats.decided += 1;
        } else {
            stats.refused += 1;
        }
        if let Err(e) = output
            .write_all(text.as_bytes())
            .and_then(|()| output.write_all(b"\n"))
            .and_then(|()| output.flush())
        {
            return (stats, Some(Stop::Write(e)));
        }
    }
}

/// The reply to a line of `n` bytes that the budget (or the allocator) could not hold.
fn over_budget(n: usize, charge: &Charge<'_>) -> String {
    let what = match charge.budget {
        Some(b) if !charge.out_of_memory => format!(
            "busy: a line of {n} bytes does not fit in the {} bytes of requests the server \
             holds at once ({} in use by other requests); send it again later, or fewer particles",
            b.limit(),
            b.in_use()
        ),
        _ => format!("out of memory for a line of {n} bytes; send fewer particles"),
    };
    serde_json::json!({ "error": format!("server: {what}") }).to_string()
}
