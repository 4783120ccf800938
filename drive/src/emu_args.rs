//! What the two drive emulators (`drive-emu` over UDP, `ecat-emu` over EtherCAT) share on
//! their command lines: the motor's scenario, the drive's units, the injected drive faults,
//! their scheduling and report. The link-specific options stay with each emulator.

use crate::cycle_time::CycleTime;
use crate::emu::{DriveEmu, Faults};
use crate::error::{DriveError, UnitsError};
use crate::units::Units;
use clap::Args;
use smiarc_contract::Scenario;
use smiarc_plant::ClassOnePlant;

/// A drive's units on the command line (the bridge's and the emulators').
#[derive(Debug, Clone, Args)]
pub struct UnitsArgs {
    /// Force constant, N/A.
    #[arg(long, default_value_t = 10.0)]
    pub force_constant: f64,
    /// Rated current, A (1000 ‰ of target torque).
    #[arg(long, default_value_t = 4.0)]
    pub rated_current: f64,
    /// Encoder increments per metre.
    #[arg(long, default_value_t = 1e7)]
    pub counts_per_m: f64,
}

impl UnitsArgs {
    /// The units, validated.
    pub fn units(&self) -> Result<Units, UnitsError> {
        let u = Units {
            force_constant: self.force_constant,
            rated_current: self.rated_current,
            counts_per_m: self.counts_per_m,
        };
        u.validate()?;
        Ok(u)
    }
}

/// The emulated drive: its motor, units, injected faults, scheduling and report.
#[derive(Debug, Clone, Args)]
pub struct EmuDriveArgs {
    /// Scenario of the motor (plant parameters, x0, h: the drive's cycle time, which the
    /// master must use too).
    #[arg(long, default_value = "paper-1khz")]
    pub scenario: String,
    /// Override a scenario field by dotted path, e.g. --set plant.theta=[…] (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub units: UnitsArgs,
    /// Inject an encoder glitch at this drive cycle (counted from 1 at the first cycle).
    #[arg(long)]
    pub glitch_at: Option<u64>,
    /// Size of the encoder glitch, increments.
    #[arg(long, default_value_t = 1 << 20)]
    pub glitch_counts: i32,
    /// Inject an over-current trip (fault 0x2310) at this drive cycle.
    #[arg(long)]
    pub trip_at: Option<u64>,
    /// SCHED_FIFO priority (0 = default scheduler; warns once where not permitted). Above
    /// the bridge's (60) by default: a real drive is its own hardware, and an emulator
    /// sharing a core with the bridge must answer as one would.
    #[arg(long, default_value_t = 65)]
    pub rt_priority: i32,
    /// Write the counters here (JSON) at exit.
    #[arg(long)]
    pub report: Option<std::path::PathBuf>,
    /// Exit after this many seconds (a safety net for tests).
    #[arg(long)]
    pub max_runtime: Option<f64>,
}

impl EmuDriveArgs {
    /// Signals, and the emulator's scheduling: off the controller's core (the last one),
    /// like the plant, at `--rt-priority`.
    pub fn schedule(&self) {
        smiarc_ipc::signals::install();
        smiarc_ipc::rt::restrict_to_shared_cores(&[]);
        if self.rt_priority > 0 {
            smiarc_ipc::rt::realtime(self.rt_priority);
        }
    }

    /// The scenario and the drive it gives, with `link` faults of the emulator's own link
    /// (drops) added to the drive faults of the command line.
    pub fn drive(&self, link: Faults) -> Result<(Scenario, DriveEmu), DriveError> {
        let sc = smiarc_contract::load_scenario(&self.scenario, &self.set)?;
        let units = self.units.units()?;
        let faults = Faults {
            encoder_glitch_at: self.glitch_at,
            glitch_counts: self.glitch_counts,
            trip_at: self.trip_at,
            ..link
        };
        let h = sc.rates.control_period_s;
        let cycle_time = CycleTime::from_seconds(h).ok_or(DriveError::CycleTime(h))?;
        let drive = DriveEmu::new(ClassOnePlant::from_scenario(&sc), units, faults, cycle_time);
        Ok((sc, drive))
    }
}
