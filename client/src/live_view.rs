//! The live view of `revctl watch` and `revctl demo`: the daemon's
//! hypotheses as JSON lines, or a terminal view (active tasks with residues
//! and gains, a timeline, latency, counters; q or Ctrl-C quits).

use std::collections::VecDeque;
use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Cell, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;
use revctl::config::DaemonConfig;
use revctl::ipc::{self, StatusPoller, WatchPorts};
use revctl::msg::{Hypothesis, Status};
use revctl::stats::Recent;

use crate::names::Names;

/// Timeline span of the terminal view.
const TIMELINE: Duration = Duration::from_secs(10);
/// Status refresh of the terminal view.
const STATUS_PERIOD: Duration = Duration::from_millis(500);
/// Received latencies the terminal view keeps (percentiles, sparkline).
const LATENCIES: usize = 200;

/// What the live loop shows and for how long.
pub struct LiveOptions {
    /// JSON lines instead of the terminal view.
    pub json: bool,
    /// Stop after this many hypotheses.
    pub count: Option<u64>,
}

/// The smoothing lag of a hypothesis (s): how far the motion it describes
/// (its window's end) lies before its newest sample.
pub fn lag_s(h: &Hypothesis) -> f64 {
    (h.stamp_ns as i128 - h.window_end_ns as i128) as f64 * 1e-9
}

/// One hypothesis as a JSON object (the `revctl watch --json` line).
pub fn hypothesis_json(h: &Hypothesis, names: &Names, latency_us: f64) -> serde_json::Value {
    serde_json::json!({
        "lag": lag_s(h),
        "seq": h.seq,
        "stamp_ns": h.stamp_ns,
        "window": [h.window_start_ns, h.window_end_ns],
        "active": names.names(h.active(), h.pool_hash),
        "residues": h.residues(),
        "gains": h.gains(),
        "latency_us": (latency_us * 10.0).round() / 10.0,
        "switched": h.flags & revctl::msg::HYPOTHESIS_SWITCHED != 0,
        "held": h.flags & revctl::msg::HYPOTHESIS_HELD != 0,
        "measured_velocities": h.flags & revctl::msg::HYPOTHESIS_MEASURED != 0,
        "samples": h.samples,
        "norm_initial": h.norm_initial,
        "norm_final": h.norm_final,
        "accepted": h.accepted,
        "rejected": h.rejected,
        "dropped": h.dropped,
    })
}

/// The live loop of `watch` and `demo`. `watchdog` is called between
/// waits; `Some(reason)` stops the loop with that error.
pub fn live(
    cfg: &DaemonConfig,
    opts: &LiveOptions,
    watchdog: &mut dyn FnMut() -> Option<String>,
) -> Result<()> {
    let mut names = Names::default();
    let ports = WatchPorts::open(cfg, "revctl-watch")?;
    if opts.json {
        json_loop(&ports, &mut names, cfg, opts.count, watchdog)
    } else {
        anyhow::ensure!(
            std::io::IsTerminal::is_terminal(&std::io::stdout()),
            "stdout is not a terminal: use --json for a stream of JSON lines"
        );
        let poller = StatusPoller::new(&ports.node, cfg)?;
        tui_loop(&ports, poller, &mut names, cfg, opts.count, watchdog)
    }
}

fn json_loop(
    ports: &WatchPorts,
    names: &mut Names,
    cfg: &DaemonConfig,
    count: Option<u64>,
    watchdog: &mut dyn FnMut() -> Option<String>,
) -> Result<()> {
    let mut out = std::io::stdout().lock();
    let mut seen = 0u64;
    let mut warned = false;
    while count.is_none_or(|n| seen < n) {
        // A signal first: on Ctrl-C the demo's children stop too, and that
        // is no error.
        if ports.stopped() {
            return Ok(());
        }
        if let Some(reason) = watchdog() {
            anyhow::bail!(reason);
        }
        let Some(batch) = ports.wait(Duration::from_millis(100))? else {
            return Ok(()); // SIGINT / SIGTERM
        };
        for h in batch {
            let latency_us = ipc::now_ns().saturating_sub(h.stamp_ns) as f64 * 1e-3;
            if !names.learn(&ports.node, cfg, h.pool_hash)? && !warned {
                warned = true;
                eprintln!(
                    "revctl: warning: no description of the daemon's task pool (hash {:#018x}) from service '{}': tasks are shown as #index",
                    h.pool_hash, cfg.services.description
                );
            }
            writeln!(out, "{}", hypothesis_json(&h, names, latency_us))?;
            seen += 1;
            if count.is_some_and(|n| seen >= n) {
                break;
            }
        }
        out.flush()?;
    }
    Ok(())
}

/// What the terminal view remembers.
struct View {
    latest: Option<Hypothesis>,
    history: VecDeque<(Instant, u64)>,
    latency_us: Recent,
    /// Smoothing lags (µs), as the latencies.
    lag_us: Recent,
    status: Option<(Instant, Status)>,
    received: u64,
}

impl View {
    fn add(&mut self, h: Hypothesis, latency_us: f64) {
        let now = Instant::now();
        let mask = h
            .active()
            .iter()
            .filter(|&&i| i < 64)
            .fold(0u64, |m, &i| m | 1 << i);
        self.history.push_back((now, mask));
        while self
            .history
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) > TIMELINE)
        {
            self.history.pop_front();
        }
        self.latency_us.push(latency_us);
        self.lag_us.push(lag_s(&h) * 1e6);
        self.latest = Some(h);
        self.received += 1;
    }
}

/// Restores the terminal however the view ends.
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

fn tui_loop(
    ports: &WatchPorts,
    mut poller: StatusPoller,
    names: &mut Names,
    cfg: &DaemonConfig,
    count: Option<u64>,
    watchdog: &mut dyn FnMut() -> Option<String>,
) -> Result<()> {
    let mut terminal = ratatui::try_init().context("cannot set up the terminal")?;
    let _guard = TerminalGuard;
    let mut view = View {
        latest: None,
        history: VecDeque::new(),
        latency_us: Recent::new(LATENCIES),
        lag_us: Recent::new(LATENCIES),
        status: None,
        received: 0,
    };
    let frame_period = Duration::from_millis(50);
    let mut last_draw: Option<Instant> = None;
    loop {
        // A signal first: on Ctrl-C the demo's children stop too, and that
        // is no error.
        if ports.stopped() {
            return Ok(());
        }
        if let Some(reason) = watchdog() {
            anyhow::bail!(reason);
        }
        let Some(batch) = ports.wait(Duration::from_millis(20))? else {
            return Ok(()); // SIGTERM (Ctrl-C arrives as a key in raw mode)
        };
        for h in batch {
            let latency_us = ipc::now_ns().saturating_sub(h.stamp_ns) as f64 * 1e-3;
            names.learn(&ports.node, cfg, h.pool_hash)?;
            view.add(h, latency_us);
        }
        if let Some(s) = poller.poll(STATUS_PERIOD) {
            view.status = Some((Instant::now(), s));
        }
        while event::poll(Duration::ZERO).context("reading the terminal")? {
            if let Event::Key(k) = event::read().context("reading the terminal")? {
                let ctrl_c =
                    k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                if k.kind == KeyEventKind::Press
                    && (k.code == KeyCode::Char('q') || k.code == KeyCode::Esc || ctrl_c)
                {
                    return Ok(());
                }
            }
        }
        if count.is_some_and(|n| view.received >= n) {
            return Ok(());
        }
        if last_draw.is_none_or(|t| t.elapsed() >= frame_period) {
            terminal
                .draw(|f| draw(f, &view, &*names, cfg))
                .context("drawing")?;
            last_draw = Some(Instant::now());
        }
    }
}

fn us(v: f64) -> String {
    if v >= 1000.0 {
        format!("{:.2} ms", v * 1e-3)
    } else {
        format!("{v:.0} µs")
    }
}

fn draw(f: &mut Frame, v: &View, names: &Names, cfg: &DaemonConfig) {
    let n_tasks = names.len() as u16;
    let [header, middle, timeline, counters, footer] = Layout::vertical([
        Constraint::Length(3),
        Constraint::Min(8),
        Constraint::Length(n_tasks + 2),
        Constraint::Length(4),
        Constraint::Length(1),
    ])
    .areas(f.area());
    let [tasks, latency] =
        Layout::horizontal([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(middle);

    let status = v
        .status
        .as_ref()
        .filter(|(t, _)| t.elapsed() < Duration::from_secs(2))
        .map(|(_, s)| s);
    let robot = names.description().map_or(String::new(), |d| {
        format!(" · {} / pool {}", d.robot_name(), d.pool_name())
    });
    let head = match status {
        Some(s) => format!(
            " revctld pid {}{robot} · up {:.0} s · {:.0} Hz · window {} s · hop {} · {} hypotheses",
            s.pid,
            s.now_ns.saturating_sub(s.up_since_ns) as f64 * 1e-9,
            s.rate_hz,
            s.window_s,
            s.hop,
            s.hypotheses
        ),
        None => format!(
            " no answer from the daemon on '{}' (is revctld running?)",
            cfg.services.status
        ),
    };
    f.render_widget(
        Paragraph::new(head).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" revctl — live task recognition "),
        ),
        header,
    );

    draw_tasks(f, tasks, v, names);
    draw_latency(f, latency, v, status);
    draw_timeline(f, timeline, v, names);

    let c = match status {
        Some(s) => vec![
            Line::from(format!(
                " accepted {} · dropped {} · filled {} · controller sessions {}",
                s.accepted, s.dropped, s.filled, s.sessions
            )),
            Line::from(format!(" rejected {}", s.rejected_by_reason())),
        ],
        None => match &v.latest {
            Some(h) => vec![Line::from(format!(
                " accepted {} · rejected {} · dropped {}",
                h.accepted, h.rejected, h.dropped
            ))],
            None => vec![Line::from(" no hypothesis yet")],
        },
    };
    f.render_widget(
        Paragraph::new(c).block(Block::default().borders(Borders::ALL).title(" Counters ")),
        counters,
    );
    f.render_widget(
        Paragraph::new(" q / Esc / Ctrl-C: quit").style(Style::default().fg(Color::DarkGray)),
        footer,
    );
}

fn draw_tasks(f: &mut Frame, area: Rect, v: &View, names: &Names) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(" Active tasks (selection order) ");
    let Some(h) = &v.latest else {
        f.render_widget(
            Paragraph::new(" waiting for hypotheses…").block(block),
            area,
        );
        return;
    };
    let rows: Vec<Row> = h
        .active()
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            Row::new(vec![
                Cell::from(format!("{}", k + 1)),
                Cell::from(names.name(i, h.pool_hash))
                    .style(Style::default().add_modifier(Modifier::BOLD)),
                Cell::from(format!("{:.2e}", h.residues[k])),
                Cell::from(format!("{:.2}", h.gains[k])),
            ])
        })
        .collect();
    let age = ipc::now_ns().saturating_sub(h.stamp_ns) as f64 * 1e-9;
    let title = format!(
        " window {:.2} s · {} samples · |Pq̇|² {:.1e} → {:.1e}{} ",
        h.window_end_ns.saturating_sub(h.window_start_ns) as f64 * 1e-9,
        h.samples,
        h.norm_initial,
        h.norm_final,
        if age > 1.0 {
            format!(" · {age:.0} s old")
        } else {
            String::new()
        }
    );
    let table = Table::new(
        rows,
        [
            Constraint::Length(3),
            Constraint::Length(14),
            Constraint::Length(10),
            Constraint::Length(8),
        ],
    )
    .header(
        Row::new(vec!["#", "task", "residue", "gain 1/s"])
            .style(Style::default().add_modifier(Modifier::UNDERLINED)),
    )
    .block(block.title_bottom(title));
    f.render_widget(table, area);
}

fn draw_latency(f: &mut Frame, area: Rect, v: &View, status: Option<&Status>) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title(" Latency (sample stamp → here) ");
    let inner = block.inner(area);
    f.render_widget(block, area);
    let [text, spark] = Layout::vertical([Constraint::Length(4), Constraint::Min(1)]).areas(inner);
    let mut lines = vec![
        Line::from(format!(
            " received   p50 {}  p99 {}",
            us(v.latency_us.quantile(0.5)),
            us(v.latency_us.quantile(0.99))
        )),
        // The smoothing lag: the motion described ends this long before
        // the newest sample, on top of the processing latency.
        Line::from(format!(
            " + lag      p50 {}  p99 {}  (window end → newest sample; {})",
            us(v.lag_us.quantile(0.5)),
            us(v.lag_us.quantile(0.99)),
            match &v.latest {
                Some(h) if h.flags & revctl::msg::HYPOTHESIS_MEASURED != 0 => {
                    "measured velocities"
                }
                _ => "differentiated angles",
            }
        )),
    ];
    if let Some(s) = status {
        lines.push(Line::from(format!(
            " published  p50 {}  p99 {}",
            us(s.latency_p50_us),
            us(s.latency_p99_us)
        )));
        lines.push(Line::from(format!(
            " per hop    p50 {}  p99 {}",
            us(s.hop_p50_us),
            us(s.hop_p99_us)
        )));
    }
    f.render_widget(Paragraph::new(lines), text);
    let data: Vec<u64> = v
        .latency_us
        .iter()
        .rev()
        .take(spark.width as usize)
        .rev()
        .map(|x| x as u64)
        .collect();
    f.render_widget(
        Sparkline::default()
            .data(&data)
            .style(Style::default().fg(Color::Cyan)),
        spark,
    );
}

fn draw_timeline(f: &mut Frame, area: Rect, v: &View, names: &Names) {
    let block = Block::default().borders(Borders::ALL).title(format!(
        " Timeline (last {} s, newest right) ",
        TIMELINE.as_secs()
    ));
    let inner = block.inner(area);
    f.render_widget(block, area);
    let label = 13usize;
    let cols = (inner.width as usize).saturating_sub(label + 1).max(1);
    let now = Instant::now();
    // Per column: the mask of the newest hypothesis received in its span.
    let mut masks: Vec<Option<u64>> = vec![None; cols];
    for &(t, m) in &v.history {
        let age = now.duration_since(t).as_secs_f64();
        let from_right = (age / TIMELINE.as_secs_f64() * cols as f64) as usize;
        if from_right < cols {
            masks[cols - 1 - from_right] = Some(m);
        }
    }
    let pool_hash = v
        .latest
        .map_or(names.description().map_or(0, |d| d.pool_hash), |h| {
            h.pool_hash
        });
    let lines: Vec<Line> = (0..names.len())
        .map(|i| {
            let bar: String = masks
                .iter()
                .map(|m| match m {
                    Some(m) if m & (1 << i) != 0 => '█',
                    Some(_) => '·',
                    None => ' ',
                })
                .collect();
            Line::from(vec![
                Span::raw(format!(
                    " {:<w$}",
                    names.name(i as u8, pool_hash),
                    w = label - 1
                )),
                Span::styled(bar, Style::default().fg(Color::Green)),
            ])
        })
        .collect();
    f.render_widget(Paragraph::new(lines), inner);
}
