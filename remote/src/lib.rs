//! smiarc beyond one machine: the identifier and the monitors over Zenoh, the 10 kHz loop
//! never on the network (docs/distributed.md).
//!
//! A stack's processes talk over iceoryx2 on one host. `smiarc zenoh-bridge` forwards the
//! identifier's traffic between a stack's iceoryx2 services and Zenoh key expressions
//! named from the stack's prefix ([`keys`]): on the stack's host ([`stack_side`]) the
//! samples go out in batches and the bounds come back; on the identifier's host
//! ([`identifier_side`]) they are republished into a local iceoryx2 prefix where an
//! ordinary `smiarc identifier` runs. The launcher's health goes out too, for remote
//! monitors ([`watch`], `smiarc top --zenoh`). Everything Zenoh is in this crate.

pub mod args;
pub mod error;
pub mod hint;
pub mod identifier_side;
pub mod journal;
pub mod keys;
pub mod link;
pub mod outbox;
pub mod report;
pub mod session;
pub mod stack_side;
pub mod watch;
pub mod wire;
pub mod zio;

pub use args::{BridgeArgs, Side};
pub use error::RemoteError;
pub use session::ZenohArgs;
use smiarc_contract::ExitCode;

/// Prints an error and returns the error exit code.
pub(crate) fn fail(e: &dyn std::fmt::Display) -> ExitCode {
    eprintln!("zenoh-bridge: error: {e}");
    ExitCode::Error
}

/// Runs `smiarc zenoh-bridge`; returns the exit code.
pub fn run(a: &BridgeArgs) -> ExitCode {
    if let Err(e) = smiarc_contract::services::check_prefix(a.key_prefix()) {
        return fail(&e);
    }
    match a.side {
        Side::Stack => stack_side::run(a),
        Side::Identifier => identifier_side::run(a),
    }
}
