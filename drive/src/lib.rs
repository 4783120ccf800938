//! A CiA 402-shaped drive on the plant side of the smiarc stack (issue 7):
//!
//! * [`cia402`]: the drive state machine (statusword 0x6041, controlword 0x6040) on both
//!   sides: the drive's transitions, and the master's next controlword towards a target;
//! * [`cycle_time`]: the cycle time both ends agree on (0x60C2);
//! * [`image`]: the cyclic process image (cyclic synchronous torque mode, 0x6060 = 10)
//!   and its fixed little-endian UDP datagram layout with a cycle counter;
//! * [`units`]: SI ↔ drive units (force constant, rated current, encoder resolution);
//! * [`emu`]: the drive emulator's core (state machine, the paper's linear motor, encoder
//!   and torque quantisation, watchdog, injectable faults), and [`emu_process`], the
//!   `drive-emu` process around it (UDP server);
//! * [`bridge`]: the `drive-bridge` process: the plant contract towards the stack, the
//!   process image towards the drive over a [`link`] (UDP, or EtherCAT: [`ecat`],
//!   ethercrab as the master on a raw socket);
//! * [`ecat_emu`]: an emulated EtherCAT CiA 402 drive (slave controller, SII, AL state
//!   machine, CoE SDO, FMMU process data, SM watchdog, faults) and its `ecat-emu` process.

pub mod bridge;
pub mod cia402;
pub mod cycle_time;
pub mod ecat;
pub mod ecat_emu;
pub mod emu;
pub mod emu_args;
pub mod emu_process;
pub mod error;
pub mod image;
pub mod link;
pub mod units;
