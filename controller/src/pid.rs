//! The PID baseline: u = −(k_p e + k_i ∫e + k_d ė), saturated at ±u_max, with conditional
//! integration (the integrator holds while the output saturates in the same direction).
//! It knows nothing of the model; it is what the ARC results are compared against.

#[derive(Debug, Clone)]
pub struct Pid {
    kp: f64,
    ki: f64,
    kd: f64,
    u_max: f64,
    h: f64,
    integral: f64,
}

impl Pid {
    pub fn new(kp: f64, ki: f64, kd: f64, u_max: f64, h: f64) -> Self {
        Pid { kp, ki, kd, u_max, h, integral: 0.0 }
    }

    /// One step with error e and its derivative ė; returns (u_unsat, u_applied).
    #[inline]
    pub fn step(&mut self, e: f64, de: f64) -> (f64, f64) {
        let u = -(self.kp * e + self.ki * self.integral + self.kd * de);
        let sat = crate::arc_law::saturate(u, self.u_max);
        // anti-windup: integrate unless saturated and the error drives further into it
        if sat == u || (u > self.u_max && e > 0.0) || (u < -self.u_max && e < 0.0) {
            self.integral += self.h * e;
        }
        (u, sat)
    }
}
