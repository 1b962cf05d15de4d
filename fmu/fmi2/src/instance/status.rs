//! The status inquiries of an [`Instance`]: `fmi2GetStatus` and
//! `fmi2Get{Real,Integer,Boolean,String}Status`. Only the last successful time and the
//! terminated flag are available (no asynchronous steps).

use super::{status_kind, Instance, Status};
use crate::logger::LogStatus;
use crate::model::Model;
use crate::state::Call;

impl<M: Model> Instance<M> {
    pub fn get_status(&mut self, kind: u32) -> Result<Status, Status> {
        let call = Call::GetStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }

    fn status_unavailable(&self, call: Call, kind: u32) -> Status {
        let what = match kind {
            status_kind::DO_STEP_STATUS | status_kind::PENDING_STATUS => {
                "is only available after fmi2DoStep returned fmi2Pending (asynchronous steps are not supported)"
            }
            status_kind::LAST_SUCCESSFUL_TIME => "is only available from fmi2GetRealStatus",
            status_kind::TERMINATED => "is only available from fmi2GetBooleanStatus",
            _ => "is not a valid fmi2StatusKind",
        };
        self.logger.log_fmt(
            LogStatus::Discard,
            "logStatusDiscard",
            format_args!("{}: status kind {kind} {what}", call.name()),
        );
        Status::Discard
    }

    pub fn get_real_status(&mut self, kind: u32) -> Result<f64, Status> {
        let call = Call::GetRealStatus;
        self.enter(call)?;
        if kind == status_kind::LAST_SUCCESSFUL_TIME {
            return Ok(self.last_successful_time);
        }
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_integer_status(&mut self, kind: u32) -> Result<i32, Status> {
        let call = Call::GetIntegerStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_boolean_status(&mut self, kind: u32) -> Result<bool, Status> {
        let call = Call::GetBooleanStatus;
        self.enter(call)?;
        if kind == status_kind::TERMINATED {
            return Ok(self.terminated);
        }
        Err(self.status_unavailable(call, kind))
    }

    pub fn get_string_status(&mut self, kind: u32) -> Result<(), Status> {
        let call = Call::GetStringStatus;
        self.enter(call)?;
        Err(self.status_unavailable(call, kind))
    }
}
