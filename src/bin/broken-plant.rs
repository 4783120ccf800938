//! `broken-plant`: a deliberately broken plant-side process, for the conformance suite's
//! own test (tests/conformance.rs). Never use it with a real plant.
//!
//! It is a whole plant-side process on the role runtime (`smiarc_ipc::shell`) and the plant
//! side's part of it (`smiarc_ipc::plant_side::PlantSide`): the paper's linear motor,
//! sample k published at t_k, its command validated and applied, a miss bridged by the
//! horizon entry or the held command, as the contract says. Its one defect: **a safe stop
//! is undone at once** (it re-arms itself without ARM_REQUEST), so the plant never applies
//! u = 0 and never reports SAFE_STOP. `smiarc conformance --plant broken-plant` must fail
//! every row that needs the safe stop, and pass the others.

use clap::Parser;
use smiarc_contract::messages::MAX_ORDER;
use smiarc_contract::Role;
use smiarc_ipc::latency::Latency;
use smiarc_ipc::lifecycle::Lifecycle;
use smiarc_ipc::plant_side::{Answer, PlantReport, PlantSide, PlantSideArgs};
use smiarc_ipc::shell::{self, Context, Flow, Outcome, RoleStep, ShellError};
use smiarc_plant::ClassOnePlant;

#[derive(Debug, Parser)]
#[command(name = "broken-plant", about = "A plant that never safe-stops (conformance test only)")]
struct Args {
    #[command(flatten)]
    plant: PlantSideArgs,
}

struct BrokenPlant {
    side: PlantSide,
    plant: ClassOnePlant,
    order: usize,
    k: u64,
    u_held: f64,
}

impl BrokenPlant {
    fn new(ctx: &Context, args: &PlantSideArgs) -> Result<Self, ShellError> {
        if ctx.sc.model.order > MAX_ORDER {
            return Err(ShellError::Config(format!("model.order exceeds the message limit {MAX_ORDER}")));
        }
        args.schedule();
        Ok(BrokenPlant {
            side: PlantSide::open(ctx, args, 10_000)?,
            plant: ClassOnePlant::from_scenario(&ctx.sc),
            order: ctx.sc.model.order,
            k: 0,
            u_held: 0.0,
        })
    }
}

impl RoleStep for BrokenPlant {
    type Report = PlantReport;

    fn started(&mut self, start_ns: u64) {
        self.side.started(start_ns);
    }

    fn step(&mut self, life: &mut Lifecycle) -> Flow {
        let k = self.k;
        if k >= self.side.steps() {
            return Flow::Completed;
        }
        let mut xbar = [0.0; MAX_ORDER];
        xbar[..self.order].copy_from_slice(self.plant.state());
        match self.side.exchange(k, xbar, self.order, self.u_held, 0, life) {
            Answer::End(flow) => return flow,
            // the defect: the safe stop is undone at once
            Answer::Missed { stopped: true } => self.side.rule.rearm(),
            Answer::Fresh { .. } | Answer::Missed { .. } => {}
        }
        let u = self.side.input();
        self.plant.step(u);
        self.u_held = u;
        self.side.after_period(k, life);
        self.k += 1;
        Flow::Continue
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

fn main() {
    let args = Args::parse();
    let pa = &args.plant;
    std::process::exit(shell::run("broken-plant", Role::Plant, &pa.stack, |ctx| BrokenPlant::new(ctx, pa)).code());
}
