//! A bridge side's events: each stamped with the time into the run, printed at once and
//! kept for the side's report; and the foreign run ids already reported.

/// The events of one side of a bridge.
#[derive(Debug, Default)]
pub struct Journal {
    /// The stderr tag (`zenoh-bridge` or `zenoh-bridge (identifier side)`).
    tag: &'static str,
    /// What each kept event starts with (`` or `identifier host, `).
    place: &'static str,
    /// The run's START on this host's clock, once seen.
    pub start_ns: Option<u64>,
    /// Every event, in order, for the report.
    pub events: Vec<String>,
    /// The foreign run ids reported so far (each once).
    foreign_seen: Vec<u64>,
}

impl Journal {
    pub fn new(tag: &'static str, place: &'static str) -> Self {
        Journal { tag, place, ..Default::default() }
    }

    /// Seconds since START (0 before it).
    pub fn t_run(&self, now: u64) -> f64 {
        self.start_ns.map_or(0.0, |s| now.saturating_sub(s) as f64 / 1e9)
    }

    /// Prints and keeps `what`, stamped.
    pub fn event(&mut self, now: u64, what: String) {
        let t = self.t_run(now);
        eprintln!("{}: {t:.3} s: {what}", self.tag);
        self.events.push(format!("{}{t:.3} s into the run: {what}", self.place));
    }

    /// Whether messages of the foreign run `run_id` are seen for the first time (to be
    /// reported once per id).
    pub fn first_foreign(&mut self, run_id: u64) -> bool {
        let first = !self.foreign_seen.contains(&run_id);
        if first {
            self.foreign_seen.push(run_id);
        }
        first
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_are_stamped_from_start_and_foreign_ids_reported_once() {
        let mut j = Journal::new("zenoh-bridge", "identifier host, ");
        j.event(5, "before".into());
        j.start_ns = Some(1_000_000_000);
        j.event(3_500_000_000, "after".into());
        assert_eq!(
            j.events,
            ["identifier host, 0.000 s into the run: before", "identifier host, 2.500 s into the run: after"]
        );
        assert!(j.first_foreign(7));
        assert!(!j.first_foreign(7));
        assert!(j.first_foreign(8));
    }
}
