//! The EtherCAT link of the drive bridge (issue 14): ethercrab as the master on a raw
//! socket, driven from the bridge's own period thread.
//!
//! * [`raw_socket`]: AF_PACKET on one interface (also the emulator's);
//! * [`pump`]: ethercrab's frames through a socket without an executor;
//! * [`pdo_map`]: the PDO mapping variants the bridge configures and their layout;
//! * [`master`]: start-up to OP with the CiA 402 set-up by SDO, the cyclic exchange;
//! * [`link`]: the bridge's transport over it (one frame per period, the working counter
//!   checked).

pub mod error;
pub mod link;
pub mod master;
pub mod pdo_map;
pub mod pump;
pub mod raw_socket;

#[cfg(test)]
mod against_emulator;
