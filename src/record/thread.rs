//! The recorder thread and the loop's side of it (see the module docs of [`super`]).

use super::error::RecordError;
use super::mcap::{Channel, McapOut};
use super::schema::Event;
use super::{ns, Recording, StepMeta};
use crate::trace::{TraceRow, TraceWriter};
use crossbeam_channel::{bounded, Receiver, Sender};
use sha2::{Digest, Sha256};
use smiarc_contract::messages::{Bounds, Command, Header, PlantSample, ProcessStatus, Telemetry};
use smiarc_contract::Scenario;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::thread::JoinHandle;

/// Rows per batch handed to the recorder thread.
const BATCH_ROWS: usize = 1024;
/// Batches in flight: the loop waits when the recorder is this far behind.
const IN_FLIGHT: usize = 8;

/// Messages that are not per period.
/// Messages that are not per period, with their log time (plant time, ns).
enum Item {
    Bounds(Box<Bounds>, u64),
    Status(ProcessStatus, u64),
    Event(Event),
}

#[derive(Default)]
struct Batch {
    meta: Vec<StepMeta>,
    vals: Vec<f64>,
    items: Vec<Item>,
}

/// The row layout: the trace's columns, then s, u_unsat, h.
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: usize,
    p: usize,
}

impl Layout {
    fn csv_width(self) -> usize {
        1 + self.n + 3 + 5 * self.p + 1
    }
    fn stride(self) -> usize {
        self.csv_width() + 3
    }
}

/// The loop's side: batches rows and messages for the recorder thread.
pub struct Recorder {
    layout: Layout,
    every: u64,
    offered: u64,
    batch: Batch,
    to_thread: Option<Sender<Batch>>,
    empties: Receiver<Batch>,
    thread: Option<JoinHandle<Result<(String, u64), RecordError>>>,
    /// CLOCK_MONOTONIC ns of plant time 0 (stack runs), for status log times.
    t0_ns: u64,
    /// The control period h, s.
    h: f64,
}

/// One recorded period, borrowed from the loop's state.
#[derive(Debug, Clone, Copy)]
pub struct Period<'a> {
    pub row: TraceRow<'a>,
    pub s: f64,
    pub u_unsat: f64,
    pub h: f64,
    pub meta: StepMeta,
}

impl Recorder {
    /// Starts the recorder thread for a run of `sc` into `dir` with `channels` in run.mcap.
    pub fn start(sc: &Scenario, dir: &Path, rec: Recording, channels: &[Channel]) -> Result<Self, RecordError> {
        let layout = Layout { n: sc.model.order, p: sc.n_params() };
        let mcap = if rec.mcap {
            let meta = BTreeMap::from([
                ("scenario".to_string(), sc.name.clone()),
                ("control_period_s".to_string(), format!("{:?}", sc.rates.control_period_s)),
                ("parameter_names".to_string(), sc.model.parameter_names.join(",")),
                ("record_every".to_string(), rec.every.to_string()),
            ]);
            Some(McapOut::create(dir, rec.encoding, channels, meta)?)
        } else {
            None
        };
        let csv = if rec.csv {
            let path = dir.join("trace.csv");
            // 32 KiB writes: a larger write(2) is a long non-preemptible stretch in the
            // kernel, which delays a real-time plant sharing the launcher's core
            let f = File::create(&path).map_err(|source| RecordError::Create { path, source })?;
            let w = BufWriter::with_capacity(32 << 10, f);
            Some(TraceWriter::new(w, layout.n, &sc.model.parameter_names, 1).map_err(RecordError::Csv)?)
        } else {
            None
        };
        let (to_thread, from_loop) = bounded::<Batch>(IN_FLIGHT);
        let (give_back, empties) = bounded::<Batch>(IN_FLIGHT + 2);
        let mut out = Outputs { layout, mcap, csv, hasher: Sha256::new(), bytes: Vec::new(), rows: 0 };
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                for mut b in from_loop {
                    out.batch(&b)?;
                    b.meta.clear();
                    b.vals.clear();
                    b.items.clear();
                    let _ = give_back.try_send(b);
                }
                out.finish()
            })
            .map_err(RecordError::Thread)?;
        Ok(Recorder {
            layout,
            every: rec.every,
            offered: 0,
            batch: Batch::default(),
            to_thread: Some(to_thread),
            empties,
            thread: Some(thread),
            t0_ns: 0,
            h: sc.rates.control_period_s,
        })
    }

    /// Plant time 0 in CLOCK_MONOTONIC ns (stack runs: the START time).
    pub fn set_t0_ns(&mut self, t0: u64) {
        self.t0_ns = t0;
    }

    /// Offers one period; kept if it falls on the `every` grid.
    #[inline]
    pub fn period(&mut self, p: &Period<'_>) -> Result<(), RecordError> {
        let take = self.every > 0 && self.offered.is_multiple_of(self.every);
        self.offered += 1;
        if !take {
            return Ok(());
        }
        let r = &p.row;
        let v = &mut self.batch.vals;
        v.push(r.t);
        v.extend_from_slice(r.xbar);
        v.extend_from_slice(&[r.x_d, r.e, r.u]);
        for g in [r.theta_hat, r.rho_l, r.rho_u, r.beta_l, r.beta_u] {
            v.extend_from_slice(g);
        }
        v.extend_from_slice(&[r.u_applied, p.s, p.u_unsat, p.h]);
        self.batch.meta.push(p.meta);
        if self.batch.meta.len() >= BATCH_ROWS {
            self.flush()?;
        }
        Ok(())
    }

    /// SMI bounds; logged at the plant time of the sample they were computed at.
    pub fn bounds(&mut self, b: &Bounds) {
        let log = ns(b.sample_k as f64 * self.h);
        self.batch.items.push(Item::Bounds(Box::new(*b), log));
    }

    /// A process status; logged at its stamp less plant time 0 ([`Recorder::set_t0_ns`]).
    pub fn status(&mut self, s: &ProcessStatus) {
        let log = s.header.stamp_ns.saturating_sub(self.t0_ns);
        self.batch.items.push(Item::Status(*s, log));
    }

    pub fn event(&mut self, t: f64, text: &str) {
        self.batch.items.push(Item::Event(Event { t, text: text.to_string() }));
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        let fresh = self.empties.try_recv().unwrap_or_else(|_| Batch {
            meta: Vec::with_capacity(BATCH_ROWS),
            vals: Vec::with_capacity(BATCH_ROWS * self.layout.stride()),
            items: vec![],
        });
        let full = std::mem::replace(&mut self.batch, fresh);
        let tx = self.to_thread.as_ref().ok_or(RecordError::Closed)?;
        if tx.send(full).is_err() {
            // the thread ended early: its error is the one to report
            return Err(self.join().err().unwrap_or(RecordError::ThreadEnded));
        }
        Ok(())
    }

    fn join(&mut self) -> Result<(String, u64), RecordError> {
        self.to_thread = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(RecordError::ThreadPanicked),
            None => Err(RecordError::Closed),
        }
    }

    /// Writes what is left, closes the files; returns the trace hash and the rows recorded.
    pub fn finish(mut self) -> Result<(String, u64), RecordError> {
        self.flush()?;
        self.join()
    }
}

/// The recorder thread's side: the files and the hash.
struct Outputs {
    layout: Layout,
    mcap: Option<McapOut>,
    csv: Option<TraceWriter<BufWriter<File>>>,
    hasher: Sha256,
    bytes: Vec<u8>,
    rows: u64,
}

impl Outputs {
    fn batch(&mut self, b: &Batch) -> Result<(), RecordError> {
        let (l, w) = (self.layout, self.layout.csv_width());
        for (meta, row) in b.meta.iter().zip(b.vals.chunks_exact(l.stride())) {
            self.bytes.clear();
            for v in &row[..w] {
                self.bytes.extend_from_slice(&v.to_le_bytes());
            }
            self.hasher.update(&self.bytes);
            self.rows += 1;
            let tr = trace_row(l, row);
            if let Some(c) = self.csv.as_mut() {
                c.row(&tr).map_err(RecordError::Csv)?;
            }
            if let Some(m) = self.mcap.as_mut() {
                write_period(m, &tr, &row[w..], meta)?;
            }
        }
        if let Some(m) = self.mcap.as_mut() {
            for it in &b.items {
                match it {
                    Item::Bounds(x, log) => m.write(Channel::Bounds, &**x, *log, stamp_or(x.header.stamp_ns, *log))?,
                    Item::Status(x, log) => m.write(Channel::Status, x, *log, stamp_or(x.header.stamp_ns, *log))?,
                    Item::Event(x) => m.write(Channel::Events, x, ns(x.t), ns(x.t))?,
                }
            }
        }
        Ok(())
    }

    fn finish(self) -> Result<(String, u64), RecordError> {
        if let Some(c) = self.csv {
            c.finish().map_err(RecordError::Csv)?;
        }
        if let Some(m) = self.mcap {
            m.finish()?;
        }
        let mut hex = String::with_capacity(64);
        for b in self.hasher.finalize() {
            let _ = write!(hex, "{b:02x}");
        }
        Ok((hex, self.rows))
    }
}

/// A header stamp as publish time; a message without one (`simulate`) is published at its
/// log time.
fn stamp_or(stamp: u64, log: u64) -> u64 {
    if stamp == 0 {
        log
    } else {
        stamp
    }
}

fn trace_row(l: Layout, row: &[f64]) -> TraceRow<'_> {
    let (n, p) = (l.n, l.p);
    let g = |i: usize| &row[1 + n + 3 + i * p..1 + n + 3 + (i + 1) * p];
    TraceRow {
        t: row[0],
        xbar: &row[1..1 + n],
        x_d: row[1 + n],
        e: row[2 + n],
        u: row[3 + n],
        theta_hat: g(0),
        rho_l: g(1),
        rho_u: g(2),
        beta_l: g(3),
        beta_u: g(4),
        u_applied: row[l.csv_width() - 1],
    }
}

fn pad<const N: usize>(v: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    a[..v.len()].copy_from_slice(v);
    a
}

/// The sample, command and telemetry messages of one period.
fn write_period(m: &mut McapOut, r: &TraceRow<'_>, extra: &[f64], meta: &StepMeta) -> Result<(), RecordError> {
    let header = Header { seq: meta.seq, stamp_ns: meta.stamp_ns, run_id: meta.run_id };
    let log = ns(r.t);
    let publish = stamp_or(meta.stamp_ns, log);
    let (order, p) = (r.xbar.len() as u32, r.theta_hat.len() as u32);
    let sample = PlantSample {
        header,
        k: meta.k,
        t: r.t,
        xbar: pad(r.xbar),
        u_applied: r.u_applied,
        order,
        status: meta.plant_status,
    };
    m.write(Channel::Sample, &sample, log, publish)?;
    let cmd = Command { header, sample_k: meta.k, u: r.u, status: meta.command_status, _reserved: 0 };
    m.write(Channel::Command, &cmd, log, publish)?;
    let tel = Telemetry {
        header,
        sample_k: meta.k,
        t: r.t,
        xbar: sample.xbar,
        x_d: r.x_d,
        e: r.e,
        s: extra[0],
        u: r.u,
        u_unsat: extra[1],
        h: extra[2],
        u_applied: r.u_applied,
        compute_ns: meta.compute_ns,
        sample_stamp_ns: meta.sample_stamp_ns,
        order,
        p,
        flags: meta.flags,
        plant_status: meta.plant_status,
        theta_hat: pad(r.theta_hat),
        rho_l: pad(r.rho_l),
        rho_u: pad(r.rho_u),
        beta_l: pad(r.beta_l),
        beta_u: pad(r.beta_u),
        samples_lost: 0,
    };
    m.write(Channel::Telemetry, &tel, log, publish)
}
