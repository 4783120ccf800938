//! Injected link faults, counted in process data frames (frames with a logical datagram;
//! the start-up's frames are never touched): a frame lost on its way back (the drive has
//! run its cycle with the frame's outputs; the master gets nothing), and a wrong working
//! counter (the outputs of the frame not taken: the drive runs its cycle with the outputs
//! it holds, the frame returns with the LRW's counter 1 instead of 3). Link down is the
//! process's (`process`): the interface goes down.

/// Every N-th process data frame from frame `from` on (N ≥ 2).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Every {
    pub every: Option<u64>,
    pub from: u64,
}

impl Every {
    pub fn hits(&self, n: u64) -> bool {
        self.every.is_some_and(|e| e >= 2 && n >= self.from && n.is_multiple_of(e))
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkFaults {
    pub drop: Every,
    pub wrong_wkc: Every,
}

impl LinkFaults {
    pub fn drop(&self, n: u64) -> bool {
        self.drop.hits(n)
    }
    pub fn wrong_wkc(&self, n: u64) -> bool {
        self.wrong_wkc.hits(n) && !self.drop.hits(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_hit_every_nth_frame_from_the_first_given() {
        let f = LinkFaults { drop: Every { every: Some(10), from: 15 }, wrong_wkc: Every { every: Some(5), from: 1 } };
        let drops: Vec<u64> = (1..=40).filter(|&n| f.drop(n)).collect();
        assert_eq!(drops, [20, 30, 40]);
        let wkc: Vec<u64> = (1..=40).filter(|&n| f.wrong_wkc(n)).collect();
        assert_eq!(wkc, [5, 10, 15, 25, 35], "a dropped frame is not also a wrong WKC");
        assert!(!LinkFaults::default().drop(2));
    }
}
