//! Faults the plant side saw: a drive's (CiA 402 statusword fault, with its error code
//! 0x603F), an encoder's (an implausible position step), a device's (EtherCAT: the drive
//! left OP, with its AL status code), the travel's (a measured x outside `plant.travel`,
//! the software position limits 0x607D). Each safe-stops the plant at once; each is listed in
//! `plant.json` (`faults`), so that the launcher names it in the run's `events`, its
//! verdict and its exit code (docs/plant-contract.md, "Faults").

use serde::{Deserialize, Serialize};

/// What faulted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The drive reported a fault in its statusword; `code` is its error code (0x603F).
    Drive,
    /// The position feedback stepped implausibly (the bridge's plausibility check).
    Encoder,
    /// The device itself (EtherCAT: it left OP; `code` is its AL status code, 0x0134).
    Device,
    /// The measured x left `plant.travel`, the software position limits (a drive's 0x607D);
    /// `code` is CiA 402's 0x8612 (reference limit).
    Travel,
}

impl FaultKind {
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Drive => "drive fault",
            FaultKind::Encoder => "encoder fault",
            FaultKind::Device => "device fault",
            FaultKind::Travel => "travel limit",
        }
    }
}

/// One fault, as `plant.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantFault {
    pub kind: FaultKind,
    /// The period in which it was seen.
    pub k: u64,
    /// Its time in the run, s (k·h).
    pub t_s: f64,
    /// The error code, `0x%04X` (drive: 0x603F; device: the AL status code), if any.
    pub code: Option<String>,
    /// What it is, in words (e.g. "continuous over-current").
    pub text: String,
}

impl PlantFault {
    /// One line: `drive fault 0x2310 (continuous over-current) at t = 1.500 s (k = 1500)`.
    pub fn line(&self) -> String {
        let code = self.code.as_ref().map(|c| format!(" {c}")).unwrap_or_default();
        let text = if self.text.is_empty() { String::new() } else { format!(" ({})", self.text) };
        format!("{}{code}{text} at t = {:.3} s (k = {})", self.kind.name(), self.t_s, self.k)
    }
}

/// The meaning of a CiA 402 / EN 50325-4 error code (0x603F), by its class where the
/// exact code is not one of the common ones.
pub fn cia402_error_text(code: u16) -> &'static str {
    match code {
        0x0000 => "no error",
        0x2310 => "continuous over-current",
        0x2320 => "short circuit at the output stage",
        0x3210 => "DC link over-voltage",
        0x3220 => "DC link under-voltage",
        0x4210 => "excess temperature of the device",
        0x5441..=0x5444 => "safe torque off / enable input",
        0x7305 => "position sensor (encoder) fault",
        0x8130 => "life guard / heartbeat error: no cycle within the watchdog time",
        0x8611 => "following error",
        0x8612 => "reference limit",
        _ => match code >> 12 {
            0x1 => "generic error",
            0x2 => "current error",
            0x3 => "voltage error",
            0x4 => "temperature error",
            0x5 => "device hardware error",
            0x6 => "device software error",
            0x7 => "additional modules (sensor, brake) error",
            0x8 => "monitoring error (communication, control)",
            0x9 => "external error",
            0xF => "additional functions error",
            _ => "error code of the manufacturer",
        },
    }
}

/// CiA 402's error code for a position outside the software position limits.
pub const TRAVEL_ERROR_CODE: u16 = 0x8612;

/// The text of a travel fault.
pub fn travel_text(x: f64, travel: [f64; 2]) -> String {
    format!(
        "measured x = {x:.6} m outside plant.travel = [{}, {}] m, the software position limits 0x607D",
        travel[0], travel[1]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_line_names_kind_code_meaning_and_time() {
        let f = PlantFault {
            kind: FaultKind::Drive,
            k: 1500,
            t_s: 1.5,
            code: Some("0x2310".into()),
            text: cia402_error_text(0x2310).into(),
        };
        assert_eq!(f.line(), "drive fault 0x2310 (continuous over-current) at t = 1.500 s (k = 1500)");
    }

    #[test]
    fn a_travel_fault_reads_as_the_drives_reference_limit() {
        let f = PlantFault {
            kind: FaultKind::Travel,
            k: 20,
            t_s: 0.002,
            code: Some("0x8612".into()),
            text: travel_text(0.31, [-0.15, 0.25]),
        };
        assert_eq!(
            f.line(),
            "travel limit 0x8612 (measured x = 0.310000 m outside plant.travel = [-0.15, 0.25] m, \
             the software position limits 0x607D) at t = 0.002 s (k = 20)"
        );
        assert!(serde_json::to_string(&f).unwrap().contains("\"kind\":\"travel\""));
    }

    #[test]
    fn unknown_codes_are_named_by_their_class() {
        assert_eq!(cia402_error_text(0x2399), "current error");
        assert_eq!(cia402_error_text(0x8700), "monitoring error (communication, control)");
        assert_eq!(cia402_error_text(0xFF01), "additional functions error");
    }

    #[test]
    fn faults_read_back_from_plant_json() {
        let f = PlantFault { kind: FaultKind::Device, k: 3, t_s: 0.003, code: None, text: "left OP".into() };
        let j = serde_json::to_string(&f).unwrap();
        assert!(j.contains("\"kind\":\"device\""), "{j}");
        assert_eq!(serde_json::from_str::<PlantFault>(&j).unwrap(), f);
    }
}
