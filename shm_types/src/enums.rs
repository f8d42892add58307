//! Enumerations carried as `u8` on the wire, with checked conversion.

/// Defines a `#[repr(u8)]` enum with `TryFrom<u8>` (rejecting unknown codes) and `as_u8`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $val:expr),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name { $($(#[$vmeta])* $variant = $val),+ }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The wire code.
            pub const fn as_u8(self) -> u8 { self as u8 }
            /// Lower-case name for logs and JSON.
            pub fn as_str(self) -> &'static str {
                match self { $($name::$variant => stringify!($variant)),+ }
            }
        }

        impl TryFrom<u8> for $name {
            type Error = crate::MessageRejectError;
            fn try_from(v: u8) -> Result<Self, Self::Error> {
                match v {
                    $($val => Ok($name::$variant),)+
                    other => Err(crate::MessageRejectError::BadEnum { field: stringify!($name), value: other }),
                }
            }
        }
    };
}

wire_enum!(
    /// What the operator asks the robot to do.
    OperatorMode {
        Passive = 0,
        Stand = 1,
        Walk = 2,
        /// Stairs with the up parameter set forced.
        StairsUp = 3,
        /// Stairs with the down parameter set forced.
        StairsDown = 4,
        /// Stairs: the robot decides up, down or flat from what its feet touch.
        Stairs = 5,
    }
);

impl OperatorMode {
    /// The name in configuration files and on the command line (`stairs_up`).
    pub fn config_name(self) -> &'static str {
        match self {
            OperatorMode::Passive => "passive",
            OperatorMode::Stand => "stand",
            OperatorMode::Walk => "walk",
            OperatorMode::StairsUp => "stairs_up",
            OperatorMode::StairsDown => "stairs_down",
            OperatorMode::Stairs => "stairs",
        }
    }

    /// The mode named `name` (as [`OperatorMode::config_name`]), `None` for anything else.
    pub fn from_config_name(name: &str) -> Option<OperatorMode> {
        OperatorMode::ALL
            .iter()
            .copied()
            .find(|m| m.config_name() == name)
    }
}

wire_enum!(
    /// What the driver is currently sending to the motors.
    DriverStatus {
        /// Motors not yet enabled.
        Starting = 0,
        /// Fresh commands pass through the safety layer.
        Running = 1,
        /// Command stale: the last good command is held.
        Holding = 2,
        /// Command missing too long, a safety request, or a blind leg: damping.
        Damping = 3,
        /// Zero torque.
        Passive = 4,
    }
);

wire_enum!(
    /// Orchestrator -> driver: an immediate safe state.
    SafetyAction { None = 0, Damp = 1, Passive = 2 }
);

wire_enum!(
    /// The processes of a stairdog run.
    ServiceId {
        CanDriver = 0,
        Estimator = 1,
        ContactTerrain = 2,
        GaitPlanner = 3,
        MpcSolver = 4,
        Sim = 5,
        Orchestrator = 6,
    }
);

impl ServiceId {
    /// The process / binary name.
    pub fn binary_name(self) -> &'static str {
        match self {
            ServiceId::CanDriver => "can_driver",
            ServiceId::Estimator => "estimator",
            ServiceId::ContactTerrain => "contact_terrain",
            ServiceId::GaitPlanner => "gait_planner",
            ServiceId::MpcSolver => "mpc_solver",
            ServiceId::Sim => "sim",
            ServiceId::Orchestrator => "stairdog",
        }
    }

    /// Looks a service up by its binary name.
    pub fn from_binary_name(name: &str) -> Option<ServiceId> {
        ServiceId::ALL
            .iter()
            .copied()
            .find(|s| s.binary_name() == name)
    }
}

wire_enum!(
    /// Life-cycle state a service reports in its heartbeat.
    ServiceState { Starting = 0, Running = 1, Degraded = 2, Stopping = 3 }
);

wire_enum!(
    /// Outcome of one MPC solve.
    MpcStatusCode {
        Solved = 0,
        AlmostSolved = 1,
        MaxIterations = 2,
        Failed = 3,
        RejectedInput = 4,
    }
);

wire_enum!(
    /// Gait the planner runs.
    GaitId { Passive = 0, StandUp = 1, Stand = 2, Trot = 3, SlowTrot = 4, StairsUp = 5, StairsDown = 6 }
);

wire_enum!(
    /// Parameter family for contact detection (SPEC 2.1: separate sets up and down).
    GaitFamily { Ordinary = 0, Up = 1, Down = 2 }
);

wire_enum!(
    /// Validity of a command / estimate.
    Validity {
        Invalid = 0,
        Valid = 1,
        /// Computed, but from degraded inputs (e.g. MPC fallback); usable.
        Degraded = 2,
    }
);
