//! The operations: every FMI call the fuzzer makes, with its arguments as data.

// ---- operations ------------------------------------------------------------------------------

/// A pointer argument: NULL, or an array (always at least as long as the length passed).
#[derive(Clone, Debug)]
pub(crate) enum Ptr<T> {
    Null,
    Arr(Vec<T>),
}

impl<T> Ptr<T> {
    pub(crate) fn ptr(&self) -> *const T {
        match self {
            Ptr::Null => std::ptr::null(),
            Ptr::Arr(v) => v.as_ptr(),
        }
    }

    /// Room for the values of a call with `n` value references from this array: `n` when
    /// there is an array (it is at least `n` long), else at most 64 (a NULL array of any length
    /// is refused before anything is written).
    pub(crate) fn out_len(&self, n: usize) -> usize {
        match self {
            Ptr::Null => n.min(64),
            Ptr::Arr(_) => n,
        }
    }
}

/// What a state-handle argument points to.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Handle {
    Slot(usize),
    Null,
    /// A readable buffer that is not an FMU state.
    Foreign,
}

/// Functions called on a foreign (non-instance) or NULL component pointer.
pub(crate) const FOREIGN_FUNCS: usize = 12;

#[derive(Clone, Debug)]
pub(crate) enum Op {
    SetDebugLogging {
        on: bool,
        n: usize,
        cats: Ptr<Option<Vec<u8>>>,
    },
    Setup {
        tol_def: i32,
        tol: f64,
        start: f64,
        stop_def: i32,
        stop: f64,
    },
    EnterInit,
    ExitInit,
    Terminate,
    Reset,
    GetReal {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetInteger {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetBoolean {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    GetString {
        vrs: Ptr<u32>,
        n: usize,
        out: bool,
    },
    SetReal {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<f64>,
    },
    SetInteger {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<i32>,
    },
    SetBoolean {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<i32>,
    },
    SetString {
        vrs: Ptr<u32>,
        n: usize,
        vals: Ptr<Option<Vec<u8>>>,
    },
    DoStep {
        t: f64,
        h: f64,
        nsp: i32,
    },
    CancelStep,
    /// kind of status function (0 GetStatus .. 4 GetStringStatus), status kind, NULL value?
    Status {
        func: u8,
        kind: u32,
        null_value: bool,
    },
    /// 0 directional derivative, 1 set input derivatives, 2 get output derivatives.
    Unsupported {
        func: u8,
        n: usize,
    },
    GetState {
        out: Handle,
        null_ptr: bool,
    },
    SetState(Handle),
    FreeState {
        h: Handle,
        null_ptr: bool,
    },
    /// SerializedFMUstateSize then SerializeFMUstate into a buffer of size + `delta` bytes
    /// (or a NULL buffer, or a NULL size pointer).
    Serialize {
        h: Handle,
        delta: i64,
        null_buf: bool,
        null_size: bool,
    },
    Deserialize {
        bytes: Vec<u8>,
        null_data: bool,
        null_state: bool,
        slot: usize,
        crafted: bool,
    },
    /// A function called with a foreign or NULL component pointer.
    Foreign {
        func: u8,
        null: bool,
    },
    /// fmi2Instantiate with one bad argument (0..9); a returned instance is freed at once.
    BadInstantiate {
        which: u8,
    },
}

pub(crate) fn op_name(op: &Op) -> &'static str {
    match op {
        Op::SetDebugLogging { .. } => "fmi2SetDebugLogging",
        Op::Setup { .. } => "fmi2SetupExperiment",
        Op::EnterInit => "fmi2EnterInitializationMode",
        Op::ExitInit => "fmi2ExitInitializationMode",
        Op::Terminate => "fmi2Terminate",
        Op::Reset => "fmi2Reset",
        Op::GetReal { .. } => "fmi2GetReal",
        Op::GetInteger { .. } => "fmi2GetInteger",
        Op::GetBoolean { .. } => "fmi2GetBoolean",
        Op::GetString { .. } => "fmi2GetString",
        Op::SetReal { .. } => "fmi2SetReal",
        Op::SetInteger { .. } => "fmi2SetInteger",
        Op::SetBoolean { .. } => "fmi2SetBoolean",
        Op::SetString { .. } => "fmi2SetString",
        Op::DoStep { .. } => "fmi2DoStep",
        Op::CancelStep => "fmi2CancelStep",
        Op::Status { func, .. } => match func {
            0 => "fmi2GetStatus",
            1 => "fmi2GetRealStatus",
            2 => "fmi2GetIntegerStatus",
            3 => "fmi2GetBooleanStatus",
            _ => "fmi2GetStringStatus",
        },
        Op::Unsupported { func, .. } => match func {
            0 => "fmi2GetDirectionalDerivative",
            1 => "fmi2SetRealInputDerivatives",
            _ => "fmi2GetRealOutputDerivatives",
        },
        Op::GetState { .. } => "fmi2GetFMUstate",
        Op::SetState(_) => "fmi2SetFMUstate",
        Op::FreeState { .. } => "fmi2FreeFMUstate",
        // Either of the two calls may have refused.
        Op::Serialize { .. } => "fmi2Serialize",
        Op::Deserialize { .. } => "fmi2DeSerializeFMUstate",
        Op::Foreign { .. } => "(foreign component)",
        Op::BadInstantiate { .. } => "fmi2Instantiate",
    }
}

/// Calls that move the state machine when the model fails (the layer's `state_changing`).
pub(crate) fn state_changing(op: &Op) -> bool {
    matches!(
        op,
        Op::Setup { .. }
            | Op::EnterInit
            | Op::ExitInit
            | Op::Terminate
            | Op::Reset
            | Op::DoStep { .. }
    )
}

pub(crate) fn short(op: &Op) -> String {
    let mut s = format!("{op:?}");
    if s.len() > 300 {
        let mut cut = 300;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
        s.push_str("...");
    }
    s
}
