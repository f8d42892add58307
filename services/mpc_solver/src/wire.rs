//! The request message <-> the core's input, in both directions side by side: the process
//! shell reads requests with `input_from_request`; `stairdog bench-mpc --live` sends the
//! benchmark's inputs with `request_from_input`.

use crate::problem::MpcProblemInput;
use shm_types::{MpcRequestV1, Zeroed};

/// Copy a (validated) request into the core's input, in place.
pub fn input_from_request(req: &MpcRequestV1, input: &mut MpcProblemInput) {
    input.tick = req.header.tick;
    input.horizon = req.horizon as usize;
    input.dt_s = req.dt_s;
    input.mu = req.mu;
    input.x0 = req.x0;
    input.x_ref = req.x_ref;
    input.contact = req.contact;
    input.r_foot_world_m = req.r_foot_world_m;
}

/// The request carrying `input` (header tick = the input's tick; the rest of the header is the
/// publisher's).
pub fn request_from_input(input: &MpcProblemInput) -> MpcRequestV1 {
    let mut r = MpcRequestV1::zeroed();
    r.header.tick = input.tick;
    r.dt_s = input.dt_s;
    r.mu = input.mu;
    r.x0 = input.x0;
    r.x_ref = input.x_ref;
    r.r_foot_world_m = input.r_foot_world_m;
    r.horizon = input.horizon as u32;
    r.contact = input.contact;
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::Validate;

    #[test]
    fn input_survives_the_round_trip_through_a_request() {
        let mut x0 = [0.0; 12];
        x0[5] = 0.25;
        let mut a = MpcProblemInput::standing(12, 0.03, 0.5, x0);
        a.tick = 77;
        a.x_ref[3][9] = 0.4;
        a.contact[2] = [1, 0, 0, 1];
        a.r_foot_world_m[1] = [0.2, 0.1, -0.25];
        let req = request_from_input(&a);
        assert!(req.validate().is_ok());
        let mut b = MpcProblemInput::standing(10, 0.01, 0.1, [0.0; 12]);
        input_from_request(&req, &mut b);
        assert_eq!(b.tick, 77);
        assert_eq!(b.horizon, 12);
        assert_eq!((b.dt_s, b.mu), (0.03, 0.5));
        assert_eq!(b.x0, a.x0);
        assert_eq!(b.x_ref, a.x_ref);
        assert_eq!(b.contact, a.contact);
        assert_eq!(b.r_foot_world_m, a.r_foot_world_m);
    }
}
