//! The drive application behind the ESC: on each process data cycle (the master's
//! outputs written to SM2) one cycle of the CiA 402 drive of `crate::emu` (its state
//! machine, the scenario's motor from plant-sim, quantisation, injected trip and encoder
//! glitch), its feedback written to the inputs. Without cycles (SAFE-OP) the inputs show
//! the drive's present state.

use super::od::Od;
use super::pdo::{Inputs, Outputs};
use crate::emu::DriveEmu;
use crate::image::{RxImage, TxImage};

pub struct App {
    pub drive: DriveEmu,
    cycle: u32,
}

fn inputs_of(tx: &TxImage) -> Inputs {
    Inputs {
        statusword: tx.statusword,
        error_code: tx.error_code,
        mode_display: tx.mode_display,
        position: tx.position,
        velocity: tx.velocity,
        torque_actual: tx.torque_actual,
    }
}

impl App {
    pub fn new(drive: DriveEmu) -> Self {
        App { drive, cycle: 0 }
    }

    /// One drive cycle with the master's outputs (the mode from the PDO when mapped, else
    /// the SDO value; the cycle time the master set in 0x60C2).
    pub fn cycle(&mut self, od: &mut Od, out: Outputs) -> Inputs {
        od.controlword = out.controlword;
        od.target_torque = out.target_torque;
        self.cycle = self.cycle.wrapping_add(1);
        let rx = RxImage {
            cycle: self.cycle,
            controlword: out.controlword,
            mode: out.mode.unwrap_or(od.mode),
            target_torque: out.target_torque,
            cycle_time: od.cycle_time,
        };
        let i = inputs_of(&self.drive.cycle(&rx));
        od.inputs = i;
        i
    }

    /// The present state as inputs (no cycle, torque actual 0).
    pub fn inputs(&self, od: &mut Od) -> Inputs {
        let d = &self.drive;
        let x = d.plant.state();
        let i = Inputs {
            statusword: d.sm.statusword(),
            error_code: d.sm.error_code(),
            mode_display: od.mode,
            position: d.units.m_to_counts(x[0]),
            velocity: d.units.mps_to_counts(x.get(1).copied().unwrap_or(0.0)),
            torque_actual: 0,
        };
        od.inputs = i;
        i
    }

    /// The outputs are gone (SM watchdog, or the master took the device out of OP): a
    /// drive whose power stage is on faults (0x8130).
    pub fn outputs_lost(&mut self) {
        self.drive.watchdog();
    }
}
