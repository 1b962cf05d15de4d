//! FMI 2.0 C types, written by hand from the standard's headers
//! `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` (FMI 2.0.x), and the names
//! of the standard's co-simulation functions ([`FMI2_CS_FUNCTIONS`]). Both sides
//! of the C API use them: the slave layer (`fmu/fmi2`, which re-exports this
//! crate as `fmi2_slave::sys`) and the host (`fmu/fmi-host`, as `fmi_host::sys`),
//! so neither depends on the other.
//!
//! Why not `fmi-sys` directly: it is used — but only as a dev-dependency.
//! `fmi-sys` contains a `#[no_mangle] extern "C" fn callback_log` (the
//! Rust side of its C logging helper); linking it into an FMU would export
//! that extra symbol from every FMU shared library, and the FMU must export
//! exactly the standard's `fmi2*` functions. So the typedefs live here, in
//! the same shape bindgen gives them (C enums as `c_uint` aliases), and the
//! test module below checks at compile time that every alias is *the same
//! type* as `fmi-sys`'s bindgen output of the official headers, and that
//! `fmi2CallbackFunctions` has the same layout. The slave layer's export macro
//! then checks every exported function against these `fmi2XXXTYPE` aliases.

#![allow(non_camel_case_types, non_upper_case_globals, non_snake_case)]

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

pub type fmi2Status = c_uint;
pub const fmi2Status_fmi2OK: fmi2Status = 0;
pub const fmi2Status_fmi2Warning: fmi2Status = 1;
pub const fmi2Status_fmi2Discard: fmi2Status = 2;
pub const fmi2Status_fmi2Error: fmi2Status = 3;
pub const fmi2Status_fmi2Fatal: fmi2Status = 4;
pub const fmi2Status_fmi2Pending: fmi2Status = 5;

pub type fmi2Type = c_uint;
pub const fmi2Type_fmi2ModelExchange: fmi2Type = 0;
pub const fmi2Type_fmi2CoSimulation: fmi2Type = 1;

pub type fmi2StatusKind = c_uint;
pub const fmi2StatusKind_fmi2DoStepStatus: fmi2StatusKind = 0;
pub const fmi2StatusKind_fmi2PendingStatus: fmi2StatusKind = 1;
pub const fmi2StatusKind_fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2StatusKind_fmi2Terminated: fmi2StatusKind = 3;

pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        componentEnvironment: fmi2ComponentEnvironment,
        instanceName: fmi2String,
        status: fmi2Status,
        category: fmi2String,
        message: fmi2String,
        ...
    ),
>;
pub type fmi2CallbackAllocateMemory =
    Option<unsafe extern "C" fn(nobj: usize, size: usize) -> *mut c_void>;
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(obj: *mut c_void)>;
pub type fmi2StepFinished = Option<
    unsafe extern "C" fn(componentEnvironment: fmi2ComponentEnvironment, status: fmi2Status),
>;

#[repr(C)]
#[derive(Debug, Copy, Clone)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: fmi2CallbackAllocateMemory,
    pub freeMemory: fmi2CallbackFreeMemory,
    pub stepFinished: fmi2StepFinished,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

pub type fmi2GetTypesPlatformTYPE = Option<unsafe extern "C" fn() -> *const c_char>;
pub type fmi2GetVersionTYPE = Option<unsafe extern "C" fn() -> *const c_char>;
pub type fmi2SetDebugLoggingTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        loggingOn: fmi2Boolean,
        nCategories: usize,
        categories: *const fmi2String,
    ) -> fmi2Status,
>;
pub type fmi2InstantiateTYPE = Option<
    unsafe extern "C" fn(
        instanceName: fmi2String,
        fmuType: fmi2Type,
        fmuGUID: fmi2String,
        fmuResourceLocation: fmi2String,
        functions: *const fmi2CallbackFunctions,
        visible: fmi2Boolean,
        loggingOn: fmi2Boolean,
    ) -> fmi2Component,
>;
pub type fmi2FreeInstanceTYPE = Option<unsafe extern "C" fn(c: fmi2Component)>;
pub type fmi2SetupExperimentTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        toleranceDefined: fmi2Boolean,
        tolerance: fmi2Real,
        startTime: fmi2Real,
        stopTimeDefined: fmi2Boolean,
        stopTime: fmi2Real,
    ) -> fmi2Status,
>;
pub type fmi2EnterInitializationModeTYPE =
    Option<unsafe extern "C" fn(c: fmi2Component) -> fmi2Status>;
pub type fmi2ExitInitializationModeTYPE =
    Option<unsafe extern "C" fn(c: fmi2Component) -> fmi2Status>;
pub type fmi2TerminateTYPE = Option<unsafe extern "C" fn(c: fmi2Component) -> fmi2Status>;
pub type fmi2ResetTYPE = Option<unsafe extern "C" fn(c: fmi2Component) -> fmi2Status>;

macro_rules! getset_type {
    ($name:ident, $ptr:ty) => {
        pub type $name = Option<
            unsafe extern "C" fn(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                nvr: usize,
                value: $ptr,
            ) -> fmi2Status,
        >;
    };
}
getset_type!(fmi2GetRealTYPE, *mut fmi2Real);
getset_type!(fmi2GetIntegerTYPE, *mut fmi2Integer);
getset_type!(fmi2GetBooleanTYPE, *mut fmi2Boolean);
getset_type!(fmi2GetStringTYPE, *mut fmi2String);
getset_type!(fmi2SetRealTYPE, *const fmi2Real);
getset_type!(fmi2SetIntegerTYPE, *const fmi2Integer);
getset_type!(fmi2SetBooleanTYPE, *const fmi2Boolean);
getset_type!(fmi2SetStringTYPE, *const fmi2String);

pub type fmi2GetFMUstateTYPE =
    Option<unsafe extern "C" fn(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status>;
pub type fmi2SetFMUstateTYPE =
    Option<unsafe extern "C" fn(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status>;
pub type fmi2FreeFMUstateTYPE =
    Option<unsafe extern "C" fn(c: fmi2Component, FMUstate: *mut fmi2FMUstate) -> fmi2Status>;
pub type fmi2SerializedFMUstateSizeTYPE = Option<
    unsafe extern "C" fn(c: fmi2Component, FMUstate: fmi2FMUstate, size: *mut usize) -> fmi2Status,
>;
pub type fmi2SerializeFMUstateTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        FMUstate: fmi2FMUstate,
        serializedState: *mut fmi2Byte,
        size: usize,
    ) -> fmi2Status,
>;
pub type fmi2DeSerializeFMUstateTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        serializedState: *const fmi2Byte,
        size: usize,
        FMUstate: *mut fmi2FMUstate,
    ) -> fmi2Status,
>;
pub type fmi2GetDirectionalDerivativeTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        vUnknown_ref: *const fmi2ValueReference,
        nUnknown: usize,
        vKnown_ref: *const fmi2ValueReference,
        nKnown: usize,
        dvKnown: *const fmi2Real,
        dvUnknown: *mut fmi2Real,
    ) -> fmi2Status,
>;
pub type fmi2SetRealInputDerivativesTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        vr: *const fmi2ValueReference,
        nvr: usize,
        order: *const fmi2Integer,
        value: *const fmi2Real,
    ) -> fmi2Status,
>;
pub type fmi2GetRealOutputDerivativesTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        vr: *const fmi2ValueReference,
        nvr: usize,
        order: *const fmi2Integer,
        value: *mut fmi2Real,
    ) -> fmi2Status,
>;
pub type fmi2DoStepTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        currentCommunicationPoint: fmi2Real,
        communicationStepSize: fmi2Real,
        noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    ) -> fmi2Status,
>;
pub type fmi2CancelStepTYPE = Option<unsafe extern "C" fn(c: fmi2Component) -> fmi2Status>;
pub type fmi2GetStatusTYPE = Option<
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Status) -> fmi2Status,
>;
pub type fmi2GetRealStatusTYPE = Option<
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2Real) -> fmi2Status,
>;
pub type fmi2GetIntegerStatusTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        s: fmi2StatusKind,
        value: *mut fmi2Integer,
    ) -> fmi2Status,
>;
pub type fmi2GetBooleanStatusTYPE = Option<
    unsafe extern "C" fn(
        c: fmi2Component,
        s: fmi2StatusKind,
        value: *mut fmi2Boolean,
    ) -> fmi2Status,
>;
pub type fmi2GetStringStatusTYPE = Option<
    unsafe extern "C" fn(c: fmi2Component, s: fmi2StatusKind, value: *mut fmi2String) -> fmi2Status,
>;

/// The names of every function the FMI 2.0 standard defines for a
/// co-simulation FMU (common + co-simulation), i.e. exactly the symbols
/// `fmi2_slave::export_fmi2!` exports and the host (`fmu/fmi-host`) resolves.
pub const FMI2_CS_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// Compile-time proof that the aliases above are the header's types.
#[cfg(test)]
mod header_check {
    use fmi_sys::fmi2 as h;

    /// `same::<A>` coerces to `fn(A) -> B` only when A and B are one type.
    fn same<T>(x: T) -> T {
        x
    }

    macro_rules! identical {
        ($($t:ident),* $(,)?) => {
            $(const _: fn(super::$t) -> h::$t = same::<super::$t>;)*
        };
    }

    identical!(
        fmi2Component,
        fmi2ComponentEnvironment,
        fmi2FMUstate,
        fmi2ValueReference,
        fmi2Real,
        fmi2Integer,
        fmi2Boolean,
        fmi2Char,
        fmi2String,
        fmi2Byte,
        fmi2Status,
        fmi2Type,
        fmi2StatusKind,
        fmi2CallbackLogger,
        fmi2CallbackAllocateMemory,
        fmi2CallbackFreeMemory,
        fmi2StepFinished,
        fmi2GetTypesPlatformTYPE,
        fmi2GetVersionTYPE,
        fmi2SetDebugLoggingTYPE,
        fmi2FreeInstanceTYPE,
        fmi2SetupExperimentTYPE,
        fmi2EnterInitializationModeTYPE,
        fmi2ExitInitializationModeTYPE,
        fmi2TerminateTYPE,
        fmi2ResetTYPE,
        fmi2GetRealTYPE,
        fmi2GetIntegerTYPE,
        fmi2GetBooleanTYPE,
        fmi2GetStringTYPE,
        fmi2SetRealTYPE,
        fmi2SetIntegerTYPE,
        fmi2SetBooleanTYPE,
        fmi2SetStringTYPE,
        fmi2GetFMUstateTYPE,
        fmi2SetFMUstateTYPE,
        fmi2FreeFMUstateTYPE,
        fmi2SerializedFMUstateSizeTYPE,
        fmi2SerializeFMUstateTYPE,
        fmi2DeSerializeFMUstateTYPE,
        fmi2GetDirectionalDerivativeTYPE,
        fmi2SetRealInputDerivativesTYPE,
        fmi2GetRealOutputDerivativesTYPE,
        fmi2DoStepTYPE,
        fmi2CancelStepTYPE,
        fmi2GetStatusTYPE,
        fmi2GetRealStatusTYPE,
        fmi2GetIntegerStatusTYPE,
        fmi2GetBooleanStatusTYPE,
        fmi2GetStringStatusTYPE,
    );

    // fmi2InstantiateTYPE differs from the header's only by naming our own
    // (layout-identical, see the test below) fmi2CallbackFunctions: every
    // other parameter type is taken from the header here.
    unsafe extern "C" fn instantiate_probe(
        _: h::fmi2String,
        _: h::fmi2Type,
        _: h::fmi2String,
        _: h::fmi2String,
        _: *const super::fmi2CallbackFunctions,
        _: h::fmi2Boolean,
        _: h::fmi2Boolean,
    ) -> h::fmi2Component {
        std::ptr::null_mut()
    }
    const _: super::fmi2InstantiateTYPE = Some(instantiate_probe);

    #[test]
    fn constants_match_header() {
        assert_eq!(super::fmi2True as u32, h::fmi2True);
        assert_eq!(super::fmi2False as u32, h::fmi2False);
        assert_eq!(super::fmi2Status_fmi2OK, h::fmi2Status_fmi2OK);
        assert_eq!(super::fmi2Status_fmi2Warning, h::fmi2Status_fmi2Warning);
        assert_eq!(super::fmi2Status_fmi2Discard, h::fmi2Status_fmi2Discard);
        assert_eq!(super::fmi2Status_fmi2Error, h::fmi2Status_fmi2Error);
        assert_eq!(super::fmi2Status_fmi2Fatal, h::fmi2Status_fmi2Fatal);
        assert_eq!(super::fmi2Status_fmi2Pending, h::fmi2Status_fmi2Pending);
        assert_eq!(
            super::fmi2Type_fmi2ModelExchange,
            h::fmi2Type_fmi2ModelExchange
        );
        assert_eq!(
            super::fmi2Type_fmi2CoSimulation,
            h::fmi2Type_fmi2CoSimulation
        );
        assert_eq!(
            super::fmi2StatusKind_fmi2DoStepStatus,
            h::fmi2StatusKind_fmi2DoStepStatus
        );
        assert_eq!(
            super::fmi2StatusKind_fmi2PendingStatus,
            h::fmi2StatusKind_fmi2PendingStatus
        );
        assert_eq!(
            super::fmi2StatusKind_fmi2LastSuccessfulTime,
            h::fmi2StatusKind_fmi2LastSuccessfulTime
        );
        assert_eq!(
            super::fmi2StatusKind_fmi2Terminated,
            h::fmi2StatusKind_fmi2Terminated
        );
        assert_eq!(&h::fmi2TypesPlatform[..], b"default\0");
        assert_eq!(&h::fmi2Version[..], b"2.0\0");
    }

    #[test]
    fn callback_struct_layout_matches_header() {
        use std::mem::{align_of, offset_of, size_of};
        type O = super::fmi2CallbackFunctions;
        type H = h::fmi2CallbackFunctions;
        assert_eq!(size_of::<O>(), size_of::<H>());
        assert_eq!(align_of::<O>(), align_of::<H>());
        assert_eq!(offset_of!(O, logger), offset_of!(H, logger));
        assert_eq!(offset_of!(O, allocateMemory), offset_of!(H, allocateMemory));
        assert_eq!(offset_of!(O, freeMemory), offset_of!(H, freeMemory));
        assert_eq!(offset_of!(O, stepFinished), offset_of!(H, stepFinished));
        assert_eq!(
            offset_of!(O, componentEnvironment),
            offset_of!(H, componentEnvironment)
        );
        // field types are identical too
        let o = O {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        };
        let _h = H {
            logger: o.logger,
            allocateMemory: o.allocateMemory,
            freeMemory: o.freeMemory,
            stepFinished: o.stepFinished,
            componentEnvironment: o.componentEnvironment,
        };
    }
}
