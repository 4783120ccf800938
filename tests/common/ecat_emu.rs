//! An emulated EtherCAT drive (`smiarc ecat-emu IFACE`) in a network namespace, at the
//! namespace's end of its veth pair; stopped (report written) or killed on drop.

use super::{kill_if_running, smiarc, terminate, Netns};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub struct EcatEmu {
    pub child: Child,
}

impl EcatEmu {
    /// Starts it with `extra` flags, its report to `report`; waits (bounded) until its
    /// socket is open.
    pub fn start(n: &Netns, extra: &[&str], report: &std::path::Path) -> EcatEmu {
        let mut child = Command::new("ip")
            .args(["netns", "exec", &n.ns, smiarc(), "ecat-emu", &n.peer, "--max-runtime", "120"])
            .args(["--report", report.to_str().unwrap()])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start ecat-emu");
        let out = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut l = String::new();
            let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut l);
            let _ = tx.send(l);
        });
        let line = rx.recv_timeout(Duration::from_secs(10)).unwrap_or_default();
        if !line.starts_with("ecat-emu: listening on") {
            let _ = child.kill();
            let _ = child.wait();
            panic!("ecat-emu did not start: `{line}`");
        }
        EcatEmu { child }
    }

    /// SIGTERM (the emulator writes its report), bounded wait, then SIGKILL.
    pub fn stop(&mut self) {
        terminate(&mut self.child);
    }
}

impl Drop for EcatEmu {
    fn drop(&mut self) {
        kill_if_running(&mut self.child);
    }
}
