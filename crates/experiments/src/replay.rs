//! `rtqmdp replay`: one self-contained HTML page that replays an [`EpisodeLog`] — the field
//! from the run's own world (on a map world the occupancy grid, and each step's lidar returns),
//! the particle cloud, the true and estimated poses, the ball, and
//! per step a bar chart of the decision's options (Q with its standard error, and votes).
//!
//! The page needs no network and works from `file://`: the log is embedded as JSON, the
//! drawing is plain canvas code. Controls: play/pause, step back and forward, a slider, a speed
//! setting; keys space (play/pause), ← → (step), Home/End. `page.html#step=K` opens at step K.
//!
//! **Fixed layout** (the browser test relies on it): the field canvas is the page's first
//! element, at (0, 0), 800 px wide; a field point (x, y) \[mm\] is drawn at
//! `(20 + (x − x_min)·s, 20 + (y_max − y)·s)` with `s = 760 / (x_max − x_min)`, the bounds being
//! the log's `field.bounds`. The true pose is a red disc of the robot's radius (at least 6 px),
//! drawn last. After drawing a step the page sets `data-step`, `data-marker-x`,
//! `data-marker-y` (the true pose's pixel) and `data-errors` (script errors so far) on `<body>`.

use crate::ExperimentError;
use crate::episode::EpisodeLog;

/// The page's size limit the tools aim for \[bytes\] (a 360-step trial with the default
/// particle subsample stays well below it).
pub const SIZE_TARGET_BYTES: usize = 5 * 1024 * 1024;

/// The HTML page replaying `log`.
/// Refuses a log the page could not replay ([`EpisodeLog::check`]: no steps, an empty field
/// box, another version …), which would give a page whose player never starts.
pub fn html(log: &EpisodeLog) -> Result<String, ExperimentError> {
    log.check()?;
    let json = script_json(&serde_json::to_string(log)?);
    let title = escape(&log.title);
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>{title}</title>\n<style>{STYLE}</style>\n</head>\n<body data-errors=\"0\">\n<canvas id=\"field\" width=\"800\" height=\"500\"></canvas><canvas id=\"chart\" width=\"460\" height=\"500\"></canvas>\n<div id=\"controls\"><button id=\"play\" title=\"space\">play</button> <button id=\"prev\" title=\"←\">◀</button> <button id=\"next\" title=\"→\">▶</button> <input id=\"slider\" type=\"range\" min=\"0\" value=\"0\"> <span id=\"label\"></span> speed <select id=\"speed\"><option value=\"0.5\">0.5×</option><option value=\"1\" selected>1×</option><option value=\"2\">2×</option><option value=\"4\">4×</option><option value=\"10\">10×</option></select></div>\n<div id=\"info\"></div>\n<div id=\"errors\"></div>\n<script type=\"application/json\" id=\"log\">{json}</script>\n<script>{SCRIPT}</script>\n</body></html>\n"
    ))
}

/// JSON text made safe inside a `<script>` element: every `<`, `>` and `&` (which JSON has
/// only inside strings) as its `\\u` escape, so that no `</script`, `<!--` or `<script` can
/// end the element early or put the HTML parser into its escaped states (a title of
/// `<!--<script>` made the player never start: `</` alone was escaped before); and U+2028 /
/// U+2029 escaped as well. `JSON.parse` reads it back unchanged.
fn script_json(json: &str) -> String {
    let mut out = String::with_capacity(json.len() + 16);
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            '\u{2028}' => out.push_str("\\u2028"),
            '\u{2029}' => out.push_str("\\u2029"),
            c => out.push(c),
        }
    }
    out
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const STYLE: &str = "body{margin:0;font:13px sans-serif;background:#fff;color:#222}\
canvas{display:inline-block;vertical-align:top}\
#controls{padding:6px 20px}#info{padding:0 20px;white-space:pre;font-family:monospace}\
#errors{color:#b00;padding:0 20px}";

const SCRIPT: &str = r##"
"use strict";
window.addEventListener("error", function (e) {
  const n = Number(document.body.dataset.errors || 0) + 1;
  document.body.dataset.errors = String(n);
  document.getElementById("errors").textContent += "script error: " + e.message + "\n";
});
const log = JSON.parse(document.getElementById("log").textContent);
const field = document.getElementById("field"), chart = document.getElementById("chart");
const fc = field.getContext("2d"), cc = chart.getContext("2d");
const [x0, x1, y0, y1] = log.field.bounds;
const pad = 20, s = (800 - 2 * pad) / (x1 - x0);
field.height = Math.round((y1 - y0) * s + 2 * pad);
chart.height = field.height;
const px = (x) => pad + (x - x0) * s, py = (y) => pad + (y1 - y) * s;
const n = log.steps.length;
const slider = document.getElementById("slider");
slider.max = String(Math.max(0, n - 1));
let step = 0, playing = false, timer = null;
// numbers that were not finite are null in the JSON
const fix = (v, k) => (typeof v === "number" ? v.toFixed(k) : "–");

function pose(p, r, fill, stroke, width) {
  const x = px(p[0]), y = py(p[1]), t = p[2] * Math.PI / 180;
  fc.beginPath(); fc.arc(x, y, r, 0, 2 * Math.PI);
  if (fill) { fc.fillStyle = fill; fc.fill(); }
  if (stroke) { fc.strokeStyle = stroke; fc.lineWidth = width; fc.stroke(); }
  fc.beginPath(); fc.moveTo(x, y);
  fc.lineTo(x + Math.cos(t) * r * 2.2, y - Math.sin(t) * r * 2.2);
  fc.strokeStyle = stroke || fill; fc.lineWidth = width || 2; fc.stroke();
}

// a map world's occupancy grid, decoded once into an image of one pixel per cell
let mapImage = null;
if (log.map) {
  const m = log.map, c = document.createElement("canvas");
  c.width = m.width; c.height = m.height;
  const g = c.getContext("2d"), img = g.createImageData(m.width, m.height);
  const colours = [[255, 255, 255], [40, 40, 40], [200, 200, 200]];
  let k = 0;
  for (let i = 0; i + 1 < m.runs.length; i += 2) {
    const col = colours[m.runs[i]] || colours[2];
    for (let j = 0; j < m.runs[i + 1] && k < m.width * m.height; j++, k++) {
      img.data[4 * k] = col[0]; img.data[4 * k + 1] = col[1]; img.data[4 * k + 2] = col[2];
      img.data[4 * k + 3] = 255;
    }
  }
  g.putImageData(img, 0, 0);
  mapImage = c;
}

function drawField(st) {
  fc.fillStyle = "#f4f9f1"; fc.fillRect(0, 0, field.width, field.height);
  if (mapImage) {
    const m = log.map;
    fc.imageSmoothingEnabled = false;
    fc.drawImage(mapImage, px(m.origin[0]), py(m.origin[1] + m.height * m.resolution),
      m.width * m.resolution * s, m.height * m.resolution * s);
  } else {
    fc.beginPath();
    log.field.outline.forEach((q, i) => i ? fc.lineTo(px(q[0]), py(q[1])) : fc.moveTo(px(q[0]), py(q[1])));
    fc.closePath(); fc.fillStyle = "#e3f0dc"; fc.fill();
    fc.strokeStyle = "#333"; fc.lineWidth = 2; fc.stroke();
  }
  fc.font = "11px sans-serif";
  for (const l of log.field.landmarks) {
    fc.fillStyle = "#6a3d9a"; fc.fillRect(px(l.x) - 5, py(l.y) - 5, 10, 10);
  }
  // the true path so far
  fc.beginPath();
  for (let k = 0; k <= st; k++) {
    const t = log.steps[k].truth;
    k ? fc.lineTo(px(t[0]), py(t[1])) : fc.moveTo(px(t[0]), py(t[1]));
  }
  fc.strokeStyle = "rgba(200,0,0,0.35)"; fc.lineWidth = 1.5; fc.stroke();
}

function draw() {
  const st = log.steps[step];
  drawField(step);
  fc.fillStyle = "rgba(60,60,60,0.55)";
  const p = st.particles;
  for (let i = 0; i + 2 < p.length; i += 3) fc.fillRect(px(p[i]) - 1, py(p[i + 1]) - 1, 2, 2);
  if (st.scan) {
    fc.fillStyle = "#1a9850";
    for (let i = 0; i + 1 < st.scan.length; i += 2) fc.fillRect(px(st.scan[i]) - 1.5, py(st.scan[i + 1]) - 1.5, 3, 3);
  }
  if (st.ball) {
    fc.beginPath(); fc.arc(px(st.ball[0]), py(st.ball[1]), Math.max(4, 40 * s), 0, 2 * Math.PI);
    fc.fillStyle = "#ff8c00"; fc.fill();
  }
  const r = Math.max(6, log.field.robot_radius * s);
  if (st.estimate) pose(st.estimate, r, null, "#1f5fd6", 2);
  pose(st.truth, r, "#ff0000", null, 2);
  drawChart(st);
  const mx = px(st.truth[0]), my = py(st.truth[1]);
  const b = document.body.dataset;
  b.step = String(step); b.markerX = mx.toFixed(1); b.markerY = my.toFixed(1);
  slider.value = String(step);
  document.getElementById("label").textContent =
    "step " + step + " / " + (n - 1) + "   t = " + st.t.toFixed(1) + " s";
  const d = st.decision;
  document.getElementById("info").textContent =
    log.title + "\n" +
    (log.actions.length ? "true pose (" : "reference pose (") + st.truth.map((v) => fix(v, 0)).join(", ") + ")   " +
    (st.estimate ? "estimate (" + st.estimate.slice(0, 3).map((v) => fix(v, 0)).join(", ") +
      ") std (" + st.estimate.slice(3).map((v) => fix(v, 0)).join(", ") + ")" : "no estimate") + "\n" +
    (log.actions.length ? "decision: " + (d ? d.choice + " (Q " + fix(d.value, 2) + ")" : "belief refused: stand") : "no decisions (a recording)") +
    "   action: " + st.action + "   collisions: " + st.collisions + "\n" +
    "particles: " + (p.length / 3) + " shown of " + st.n_particles + " (every k-th, k = " +
    st.stride + "); " + log.particles_note + "\n" +
    (log.map ? "red: " + (log.actions.length ? "true pose" : "reference pose") + " and path   blue: estimate   grey: particles   green: the latest scan's returns (from " + log.map.scan_from + ")"
      : "red: true pose and path   blue: estimate   grey: particles   orange: ball   purple: landmarks");
}

function drawChart(st) {
  cc.fillStyle = "#fff"; cc.fillRect(0, 0, chart.width, chart.height);
  cc.fillStyle = "#222"; cc.font = "12px sans-serif";
  const d = st.decision;
  if (!d || !d.options.length) { cc.fillText(log.actions.length ? "no options (belief refused)" : "no decisions (a recording)", 10, 20); return; }
  const opts = d.options.slice(0, 15);
  const qs = opts.map((o) => o[1]).filter((v) => typeof v === "number");
  const lo = Math.min(...qs, 0), hi = Math.max(...qs, 0);
  const span = (hi - lo) || 1, left = 80, w = chart.width - left - 70;
  const rowH = Math.min(28, (chart.height - 40) / opts.length);
  cc.fillText("options: Q ± s.e. (bars), votes (right)", 10, 16);
  opts.forEach((o, i) => {
    const y = 30 + i * rowH;
    if (typeof o[1] === "number") {
      const z = left + (0 - lo) / span * w, q = left + (o[1] - lo) / span * w;
      cc.fillStyle = o[0] === d.choice ? "#1f5fd6" : "#9ab";
      cc.fillRect(Math.min(z, q), y, Math.abs(q - z), rowH * 0.7);
      if (typeof o[2] === "number") {
        const e = o[2] / span * w;
        cc.strokeStyle = "#222"; cc.beginPath();
        cc.moveTo(q - e, y + rowH * 0.35); cc.lineTo(q + e, y + rowH * 0.35); cc.stroke();
      }
    }
    cc.fillStyle = "#222";
    cc.fillText(o[0], 4, y + rowH * 0.6);
    cc.fillText(fix(o[1], 1) + "  " + fix(o[3], 2), left + w + 6, y + rowH * 0.6);
  });
}

function go(k) { step = Math.max(0, Math.min(n - 1, k)); draw(); }
function tick() {
  if (!playing) return;
  if (step >= n - 1) { toggle(); return; }
  go(step + 1);
  const speed = Number(document.getElementById("speed").value);
  timer = setTimeout(tick, 1000 * log.action_duration_s / speed);
}
function toggle() {
  playing = !playing;
  document.getElementById("play").textContent = playing ? "pause" : "play";
  clearTimeout(timer);
  if (playing) tick();
}
document.getElementById("play").onclick = toggle;
document.getElementById("prev").onclick = () => go(step - 1);
document.getElementById("next").onclick = () => go(step + 1);
slider.oninput = () => go(Number(slider.value));
document.addEventListener("keydown", (e) => {
  if (e.key === " ") { e.preventDefault(); toggle(); }
  else if (e.key === "ArrowLeft") go(step - 1);
  else if (e.key === "ArrowRight") go(step + 1);
  else if (e.key === "Home") go(0);
  else if (e.key === "End") go(n - 1);
});
const m = /step=(\d+)/.exec(location.hash);
go(m ? Number(m[1]) : 0);
"##;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::EpisodeRecorder;
    use rtqmdp_world::World;

    /// A 360-step trial with 1000 particles and 41 options per decision (the worst case of
    /// §3.4: the cap, the paper's particle count, every option considered) stays under the
    /// size target with the default subsample of 300 particles.
    #[test]
    fn a_360_step_trial_with_1000_particles_fits_the_size_target() {
        use rtqmdp_decide::{Choice, Decision, OptionValue};
        use rtqmdp_sim::closed_loop::{DecisionView, LoopObserver};
        use rtqmdp_world::{Pose, rng_from_seed};
        let w = World::default();
        let mut rec = EpisodeRecorder::new(&w, "size", 300);
        let mut rng = rng_from_seed(1, 0);
        let particles: Vec<Pose> = (0..1000)
            .map(|_| w.field.sample_free_pose(&mut rng))
            .collect();
        let weights = vec![1e-3; 1000];
        let options: Vec<OptionValue> = (0..=w.actions.len())
            .map(|i| OptionValue {
                choice: Choice::from_index(i, w.actions.len()),
                q: -12.345_678 - i as f64,
                std_error: 0.123_456,
                votes: 0.012_345,
            })
            .collect();
        let votes = vec![0.0; w.actions.len() + 1];
        for step in 0..360u64 {
            let d = Decision {
                choice: Choice::Walk(3),
                value: -12.345_678,
                std_error: 0.1,
                options: &options,
                votes: &votes,
                particles: 1000,
                evaluated: 1000,
                elapsed: std::time::Duration::ZERO,
            };
            LoopObserver::<()>::on_decision(
                &mut rec,
                &DecisionView {
                    step,
                    t_s: step as f64 * 0.5,
                    truth: particles[0],
                    collisions: 0,
                    particles: &particles,
                    weights: &weights,
                    observation: &(),
                    decision: Ok(&d),
                    decide_ns: 0,
                },
            );
        }
        let log = rec.finish();
        assert_eq!(log.steps.len(), 360);
        assert_eq!(log.steps[0].particles.len(), 3 * 250);
        let page = html(&log).unwrap();
        assert!(
            page.len() < SIZE_TARGET_BYTES,
            "{} bytes for 360 steps",
            page.len()
        );
    }

    /// A log of one step titled `title`, its action named `action`.
    fn one_step_log(title: &str, action: &str) -> EpisodeLog {
        use crate::episode::StepLog;
        let w = World::default();
        let mut log = EpisodeRecorder::new(&w, title, 10).finish();
        log.actions[0] = action.to_string();
        log.steps.push(StepLog {
            t: 0.0,
            truth: [0.0, 0.0, 0.0],
            ball: None,
            estimate: None,
            n_particles: 1,
            particles: vec![0, 0, 0],
            stride: 1,
            decision: None,
            action: action.to_string(),
            collisions: 0,
            scan: None,
        });
        log
    }

    /// The embedded JSON: from the log element's start to the first `</script>`.
    fn embedded_json(page: &str) -> &str {
        let start = page.find("id=\"log\">").unwrap() + 9;
        let end = start + page[start..].find("</script>").unwrap();
        &page[start..end]
    }

    #[test]
    fn the_page_embeds_the_log_and_escapes_script_ends() {
        let log = one_step_log("a </script> title & more", "F100");
        let page = html(&log).unwrap();
        assert!(page.starts_with("<!DOCTYPE html>"));
        // the title is escaped in <title>, and the JSON cannot close the script element
        assert!(page.contains("<title>a &lt;/script&gt; title &amp; more</title>"));
        let back: EpisodeLog = serde_json::from_str(embedded_json(&page)).unwrap();
        assert_eq!(back, log);
        assert!(!page.contains("http://") && !page.contains("https://"));
    }

    /// Text that opens an HTML comment and a script inside the embedded JSON put the parser
    /// into its escaped states, so the player never started (`</` alone was escaped): now no
    /// `<`, `>` or `&` of the log reaches the page's script element.
    #[test]
    fn hostile_text_cannot_reach_the_script_element() {
        let evil = "<!--<script>alert(1)</script><script>\u{2028}";
        let log = one_step_log(evil, evil);
        let page = html(&log).unwrap();
        let json = embedded_json(&page);
        assert!(!json.contains(['<', '>', '&', '\u{2028}']), "{json}");
        let back: EpisodeLog = serde_json::from_str(json).unwrap();
        assert_eq!(back, log);
        assert_eq!(back.title, evil);
    }

    /// Logs the page cannot replay are refused when read and when rendered (they exited 0
    /// with a broken page).
    #[test]
    fn logs_a_page_cannot_replay_are_refused() {
        let good = one_step_log("t", "F100");
        let text = serde_json::to_string(&good).unwrap();
        EpisodeLog::parse(&text, "good").unwrap();
        let mut cases: Vec<(EpisodeLog, &str)> = Vec::new();
        let mut empty = good.clone();
        empty.steps.clear();
        cases.push((empty, "steps"));
        let mut flat = good.clone();
        flat.field.bounds = [0.0, 0.0, 0.0, 0.0];
        cases.push((flat, "field.bounds"));
        let mut future = good.clone();
        future.version = 99;
        cases.push((future, "version"));
        let mut other = good.clone();
        other.format = "other".into();
        cases.push((other, "format"));
        let mut ragged = good.clone();
        ragged.steps[0].particles.push(1);
        cases.push((ragged, "steps[].particles"));
        for (log, field) in cases {
            let e = html(&log).unwrap_err().to_string();
            assert!(e.starts_with(field), "{field}: {e}");
            let text = serde_json::to_string(&log).unwrap();
            let e = EpisodeLog::parse(&text, "x.json").unwrap_err().to_string();
            assert!(e.starts_with(field), "{field}: {e}");
        }
    }
}
