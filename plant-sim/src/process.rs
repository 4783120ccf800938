//! The `plant-sim` process: the reference implementation of the plant contract
//! (docs/plant-contract.md). Its step, on the role runtime (`smiarc_ipc::shell`) and the
//! plant side's part of it (`smiarc_ipc::plant_side::PlantSide`), around [`ClassOnePlant`]:
//!
//! * publishes sample k (x̄(t_k), the input held over [t_{k−1}, t_k], status bits) on
//!   `<prefix>/plant/sample`, then waits for the command answering k on
//!   `<prefix>/controller/command`;
//! * **lockstep**: integrates [t_k, t_{k+1}] only after that command arrived (bounded
//!   wait: `--peer-timeout`), so the run is the same as `smiarc simulate`;
//! * **realtime**: sample k is published at t_k on the wall clock (absolute
//!   `clock_nanosleep` deadlines, then a short spin); the command must arrive within
//!   `--deadline-fraction`·h. A miss is counted and the controller's horizon entry for
//!   the period is applied (the last command is held where the controller sends no
//!   horizon); when the horizon, the time budget or the leaky miss counter of the
//!   scenario's `[supervision]` runs out, the plant applies the safe command u = 0 and
//!   reports a safe stop (status bit SAFE_STOP), until the controller re-arms it with a
//!   command carrying ARM_REQUEST (`smiarc_ipc::plant_side`). A drive bridge follows the
//!   same rule.
//!
//! Every command is validated (run id, finite, |u| ≤ u_max, increasing seq, answering the
//! current sample); a rejected one is counted and never applied.

use crate::{ClassOnePlant, Outliers};
use clap::Parser;
use smiarc_contract::messages::{sample_status, MAX_ORDER};
use smiarc_contract::{ExitCode, Role};
use smiarc_ipc::latency::Latency;
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::plant_side::{Answer, PlantReport, PlantSide, PlantSideArgs};
use smiarc_ipc::shell::{self, Context, Flow, Outcome, RoleStep, ShellError};

#[derive(Debug, Parser)]
#[command(
    name = "plant-sim",
    about = "Simulated plant of the smiarc stack (reference implementation of the plant contract)"
)]
pub struct PlantArgs {
    #[command(flatten)]
    pub plant: PlantSideArgs,
}

/// The simulated plant's step.
struct PlantSim {
    side: PlantSide,
    plant: ClassOnePlant,
    outliers: Outliers,
    order: usize,
    k: u64,
    u_held: f64,
}

impl PlantSim {
    fn new(ctx: &Context, args: &PlantSideArgs) -> Result<Self, ShellError> {
        let sc = &ctx.sc;
        if sc.model.order > MAX_ORDER {
            return Err(ShellError::Config(format!(
                "model.order {} exceeds the message limit {MAX_ORDER}",
                sc.model.order
            )));
        }
        args.schedule();
        // leave the core to the identifier between polls (lock-step: it computes meanwhile)
        let nap_ns = if ctx.lockstep() { 20_000 } else { 10_000 };
        Ok(PlantSim {
            side: PlantSide::open(ctx, args, nap_ns)?,
            plant: ClassOnePlant::from_scenario(sc),
            outliers: ClassOnePlant::outliers_from_scenario(sc),
            order: sc.model.order,
            k: 0,
            u_held: 0.0,
        })
    }
}

impl RoleStep for PlantSim {
    type Report = PlantReport;

    fn started(&mut self, start_ns: u64) {
        self.side.started(start_ns);
    }

    /// Sample k: publish x̄(t_k), take its command (or the stand-in), integrate [t_k, t_{k+1}].
    fn step(&mut self, life: &mut Lifecycle) -> Flow {
        let k = self.k;
        if k >= self.side.steps() {
            return Flow::Completed;
        }
        let mut xbar = [0.0; MAX_ORDER];
        self.outliers.measure(k, self.plant.state(), &mut xbar[..self.order]);
        let extra = if self.outliers.is_outlier(k) { sample_status::OUTLIER_INJECTED } else { 0 };
        if let Answer::End(flow) = self.side.exchange(k, xbar, self.order, self.u_held, extra, life) {
            return flow;
        }
        let u = self.side.input();
        self.plant.step(u);
        self.u_held = u;
        self.side.after_period(k, life);
        self.k += 1;
        if self.k == self.side.steps() {
            Flow::Completed
        } else {
            Flow::Continue
        }
    }

    fn report(&mut self, outcome: &Outcome) -> PlantReport {
        self.side.report(outcome, self.plant.state())
    }

    fn histograms(&self) -> Vec<&Latency> {
        self.side.histograms()
    }

    fn log_lines(&self, rep: &PlantReport) -> Vec<String> {
        PlantSide::log_lines(rep, &self.side.rtt)
    }
}

/// Runs the plant process; returns its exit code.
pub fn run(args: PlantArgs) -> ExitCode {
    let pa = &args.plant;
    shell::run("plant-sim", Role::Plant, &pa.stack, |ctx| PlantSim::new(ctx, pa))
}
