//! The drive emulator's core, without the socket: a CiA 402 drive in cyclic synchronous
//! torque mode with the paper's linear motor (51) inside ([`ClassOnePlant`], RK4).
//!
//! Cycle semantics (one master datagram = one drive cycle of length h): the datagram with
//! master cycle c carries the target torque for [t_c, t_{c+1}]. The drive integrates its
//! motor over that period with the torque it actually applies (per-mille quantised, 0 when
//! the power stage is off) and answers with the feedback at t_{c+1}: encoder position and
//! velocity (quantised to increments), torque actual (what was applied over the period),
//! statusword and error code. Master cycles that never arrived (lost datagrams) are
//! integrated first, with the last torque held, as a drive does when a frame is missing.
//!
//! Faults: a watchdog (no datagram for `watchdog_periods`·h while the power stage is on →
//! fault 0x8130), and injected ones: an encoder glitch (position off by
//! `glitch_counts` for one answer at the first answered drive cycle ≥ K), an over-current
//! trip (fault 0x2310 at the first answered drive cycle ≥ K), and dropping every N-th datagram (no answer, the torque of that cycle
//! is not taken).
//!
//! Cycle time: the drive has one (0x60C2, its scenario's h) and answers with it; a master
//! image whose cycle time is another gets only "disable voltage" applied (the power stage
//! never comes on; counted in `cycle_time_mismatch`).
//!
//! Sessions: a master that has gone silent (the process measures the watchdog time) may
//! be followed by a new one whose cycle counter starts again ([`DriveEmu::new_session`]):
//! the drive keeps its state (a fault stays until reset) and its motor where it is.

use crate::cia402::{cw, error_code, DriveStateMachine, State, MODE_CST};
use crate::cycle_time::CycleTime;
use crate::image::{RxImage, TxImage};
use crate::units::Units;
use serde::Serialize;
use smiarc_plant::ClassOnePlant;

/// Faults to inject (cycle numbers are drive cycles, counted from 1).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    pub encoder_glitch_at: Option<u64>,
    pub glitch_counts: i32,
    pub trip_at: Option<u64>,
    /// Drop every N-th datagram received (N ≥ 2), from `drop_from` on.
    pub drop_every: Option<u64>,
    pub drop_from: u64,
}

/// What the emulator counts (its report).
#[derive(Debug, Clone, Default, Serialize)]
pub struct EmuCounters {
    pub datagrams_received: u64,
    pub datagrams_answered: u64,
    pub datagrams_dropped_injected: u64,
    pub datagrams_invalid: u64,
    /// Datagrams with a cycle counter not newer than the last one (duplicates, reordering).
    pub datagrams_stale: u64,
    /// Master cycles that never arrived (integrated with the torque held).
    pub master_cycles_missing: u64,
    pub watchdog_faults: u64,
    pub trips: u64,
    pub encoder_glitches: u64,
    pub faults_reset: u64,
    pub wrong_mode_cycles: u64,
    pub cycles_enabled: u64,
    pub drive_cycles: u64,
    /// Cycles whose master image carried another cycle time (only disable applied).
    pub cycle_time_mismatch: u64,
    /// Masters served (a new one after the previous one went silent).
    pub sessions: u64,
    /// Datagrams from another address while a master was active (not answered).
    pub datagrams_foreign: u64,
}

/// The emulated drive.
pub struct DriveEmu {
    pub sm: DriveStateMachine,
    pub plant: ClassOnePlant,
    pub units: Units,
    pub faults: Faults,
    pub counters: EmuCounters,
    /// The drive's own cycle time (0x60C2).
    pub cycle_time: CycleTime,
    last_cycle: Option<u32>,
    torque_pm: i16,
    last_state: State,
}

impl DriveEmu {
    pub fn new(plant: ClassOnePlant, units: Units, faults: Faults, cycle_time: CycleTime) -> Self {
        DriveEmu {
            sm: DriveStateMachine::new(),
            plant,
            units,
            faults,
            counters: EmuCounters { sessions: 1, ..Default::default() },
            cycle_time,
            last_cycle: None,
            torque_pm: 0,
            last_state: State::SwitchOnDisabled,
        }
    }

    /// The watchdog fired (the caller measures the time since the last datagram).
    pub fn watchdog(&mut self) {
        if self.sm.state().torque_enabled() || self.sm.state() == State::SwitchedOn {
            self.sm.fault(error_code::WATCHDOG);
            self.counters.watchdog_faults += 1;
            self.torque_pm = 0;
        }
    }

    /// A new master (the previous one went silent): its cycle counter starts afresh.
    pub fn new_session(&mut self) {
        self.last_cycle = None;
        self.counters.sessions += 1;
    }

    /// Whether the datagram's cycle counter continues the current session (newer than the
    /// last one); an undecodable datagram does not.
    pub fn continues_session(&self, bytes: &[u8]) -> bool {
        match (RxImage::decode(bytes), self.last_cycle) {
            (Ok(rx), Some(l)) => {
                let d = rx.cycle.wrapping_sub(l);
                d != 0 && d <= u32::MAX / 2
            }
            (Ok(_), None) => true,
            (Err(_), _) => false,
        }
    }

    /// Whether the watchdog is armed (it guards a drive whose power stage is on).
    pub fn watchdog_armed(&self) -> bool {
        matches!(self.sm.state(), State::SwitchedOn | State::OperationEnabled)
    }

    /// Handles one received datagram; returns the answer, or `None` (dropped, invalid,
    /// stale).
    pub fn on_datagram(&mut self, bytes: &[u8]) -> Option<TxImage> {
        self.counters.datagrams_received += 1;
        let rx = match RxImage::decode(bytes) {
            Ok(r) => r,
            Err(_) => {
                self.counters.datagrams_invalid += 1;
                return None;
            }
        };
        if let Some(n) = self.faults.drop_every {
            if n >= 2
                && self.counters.datagrams_received >= self.faults.drop_from
                && self.counters.datagrams_received.is_multiple_of(n)
            {
                self.counters.datagrams_dropped_injected += 1;
                return None;
            }
        }
        // cycles since the last one (wrapping u32 counter)
        let gap = match self.last_cycle {
            Some(l) => {
                let d = rx.cycle.wrapping_sub(l);
                if d == 0 || d > u32::MAX / 2 {
                    self.counters.datagrams_stale += 1;
                    return None;
                }
                d
            }
            None => 1,
        };
        self.last_cycle = Some(rx.cycle);
        // missing master cycles: integrate with the torque held
        for _ in 1..gap {
            self.counters.master_cycles_missing += 1;
            self.step_physics(self.torque_pm);
        }
        Some(self.cycle(&rx))
    }

    fn step_physics(&mut self, pm: i16) {
        let f = if self.sm.state().torque_enabled() { self.units.permille_to_force(pm) } else { 0.0 };
        self.plant.step(f);
        self.counters.drive_cycles += 1;
    }

    /// One drive cycle with a valid image.
    pub fn cycle(&mut self, rx: &RxImage) -> TxImage {
        let controlword = if rx.cycle_time.same_as(self.cycle_time) {
            rx.controlword
        } else {
            self.counters.cycle_time_mismatch += 1;
            cw::DISABLE_VOLTAGE
        };
        let state = self.sm.apply(controlword);
        if self.last_state == State::Fault && state == State::SwitchOnDisabled {
            self.counters.faults_reset += 1;
        }
        let cyc = self.counters.drive_cycles + 1;
        // at the first answered cycle from K on (cycle K itself may be one that was lost)
        if self.faults.trip_at.is_some_and(|k| cyc >= k) && self.counters.trips == 0 {
            self.sm.fault(error_code::OVER_CURRENT);
            self.counters.trips += 1;
        }
        let mut torque = 0i16;
        if self.sm.state().torque_enabled() {
            if rx.mode == MODE_CST {
                torque = rx.target_torque;
            } else {
                self.counters.wrong_mode_cycles += 1;
            }
            self.counters.cycles_enabled += 1;
        }
        self.torque_pm = torque;
        self.step_physics(torque);
        let x = self.plant.state();
        let mut pos = self.units.m_to_counts(x[0]);
        if self.faults.encoder_glitch_at.is_some_and(|k| cyc >= k) && self.counters.encoder_glitches == 0 {
            pos = pos.wrapping_add(self.faults.glitch_counts);
            self.counters.encoder_glitches += 1;
        }
        self.last_state = self.sm.state();
        self.counters.datagrams_answered += 1;
        TxImage {
            cycle: rx.cycle,
            statusword: self.sm.statusword(),
            mode_display: if self.sm.state().torque_enabled() { rx.mode } else { MODE_CST },
            error_code: self.sm.error_code(),
            torque_actual: torque,
            position: pos,
            velocity: self.units.mps_to_counts(x.get(1).copied().unwrap_or(0.0)),
            drive_cycles: self.counters.drive_cycles as u32,
            cycle_time: self.cycle_time,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::{next_controlword, Target};

    const MS1: CycleTime = CycleTime { value: 1, index: -3 };

    fn emu(f: Faults) -> DriveEmu {
        let sc = smiarc_contract::load_scenario("paper-1khz", &[]).unwrap();
        DriveEmu::new(ClassOnePlant::from_scenario(&sc), Units::default(), f, MS1)
    }

    fn img(cycle: u32, controlword: u16, target_torque: i16) -> RxImage {
        RxImage { cycle, controlword, mode: MODE_CST, target_torque, cycle_time: MS1 }
    }

    fn enable(e: &mut DriveEmu, cycle: &mut u32) -> TxImage {
        let mut c = 0;
        let mut tx = TxImage::default();
        for _ in 0..4 {
            c = next_controlword(State::from_statusword(e.sm.statusword()), Target::Enabled, c);
            *cycle += 1;
            tx = e.on_datagram(&img(*cycle, c, 0).encode()).unwrap();
        }
        tx
    }

    #[test]
    fn torque_moves_the_motor_only_when_enabled_and_is_quantised() {
        let mut e = emu(Faults::default());
        let mut cyc = 0;
        // not enabled: 500 ‰ does nothing
        cyc += 1;
        let tx = e.on_datagram(&img(cyc, 0, 500).encode()).unwrap();
        assert_eq!(tx.torque_actual, 0);
        let tx = enable(&mut e, &mut cyc);
        assert_eq!(State::from_statusword(tx.statusword), State::OperationEnabled);
        let x0 = e.plant.state()[0];
        for _ in 0..100 {
            cyc += 1;
            let tx = e.on_datagram(&img(cyc, cw::ENABLE_OPERATION, 250).encode()).unwrap();
            assert_eq!(tx.torque_actual, 250);
            assert_eq!(tx.cycle, cyc);
        }
        let x = e.plant.state()[0];
        assert!(x - x0 > 1e-3, "moved {}", x - x0);
        let tx = e.on_datagram(&img(cyc + 1, cw::ENABLE_OPERATION, 0).encode()).unwrap();
        assert_eq!(tx.position, Units::default().m_to_counts(e.plant.state()[0]));
    }

    #[test]
    fn injected_faults_happen_at_their_cycles() {
        let mut e =
            emu(Faults { trip_at: Some(10), encoder_glitch_at: Some(7), glitch_counts: 1 << 20, ..Default::default() });
        let mut cyc = 0;
        enable(&mut e, &mut cyc);
        let mut states = vec![];
        let mut glitch = None;
        for _ in 0..8 {
            cyc += 1;
            let tx = e.on_datagram(&img(cyc, cw::ENABLE_OPERATION, 0).encode()).unwrap();
            if tx.drive_cycles == 7 {
                glitch = Some(tx.position);
            }
            states.push((tx.drive_cycles, State::from_statusword(tx.statusword), tx.error_code));
        }
        assert!(glitch.unwrap().abs() >= (1 << 20) - 1000);
        assert_eq!(e.counters.encoder_glitches, 1);
        let at10 = states.iter().find(|s| s.0 == 10).unwrap();
        assert!(at10.1.is_fault() && at10.2 == error_code::OVER_CURRENT, "{states:?}");
        assert_eq!(e.sm.state(), State::Fault);
        assert_eq!(e.counters.trips, 1);
    }

    #[test]
    fn dropped_and_missing_cycles_are_counted_and_integrated() {
        let mut e = emu(Faults { drop_every: Some(5), drop_from: 1, ..Default::default() });
        let mut answered = 0;
        for c in 1..=21u32 {
            if e.on_datagram(&img(c, 0, 0).encode()).is_some() {
                answered += 1;
            }
        }
        assert_eq!(answered, 17);
        assert_eq!(e.counters.datagrams_dropped_injected, 4);
        // the physics still advanced 21 cycles (the dropped ones with the torque held)
        assert_eq!(e.counters.drive_cycles, 21);
        assert_eq!(e.counters.master_cycles_missing, 4);
        // a duplicate is stale
        assert!(e.on_datagram(&RxImage { cycle: 19, ..Default::default() }.encode()).is_none());
        assert_eq!(e.counters.datagrams_stale, 1);
    }

    #[test]
    fn the_watchdog_faults_an_enabled_drive() {
        let mut e = emu(Faults::default());
        e.watchdog();
        assert_eq!(e.sm.state(), State::SwitchOnDisabled, "not armed while disabled");
        let mut cyc = 0;
        enable(&mut e, &mut cyc);
        assert!(e.watchdog_armed());
        e.watchdog();
        assert!(e.sm.state().is_fault());
        assert_eq!(e.sm.error_code(), error_code::WATCHDOG);
    }

    #[test]
    fn a_master_with_another_cycle_time_is_never_enabled() {
        let mut e = emu(Faults::default());
        let fast = CycleTime { value: 1, index: -4 };
        let mut c = 0;
        for cyc in 1..=8u32 {
            c = next_controlword(State::from_statusword(e.sm.statusword()), Target::Enabled, c);
            let rx = RxImage { cycle_time: fast, ..img(cyc, c, 0) };
            let tx = e.on_datagram(&rx.encode()).unwrap();
            assert_eq!(State::from_statusword(tx.statusword), State::SwitchOnDisabled);
            assert_eq!(tx.cycle_time, MS1, "the answer carries the drive's own cycle time");
        }
        assert_eq!(e.counters.cycle_time_mismatch, 8);
    }

    #[test]
    fn a_new_master_after_silence_starts_its_own_cycle_count() {
        let mut e = emu(Faults::default());
        let mut cyc = 0;
        enable(&mut e, &mut cyc);
        assert!(!e.continues_session(&img(1, 0, 0).encode()), "a restarted counter is stale");
        e.new_session();
        let mut c2 = 0;
        let tx = enable(&mut e, &mut c2);
        assert_eq!(State::from_statusword(tx.statusword), State::OperationEnabled);
        assert_eq!(e.counters.sessions, 2);
    }
}
