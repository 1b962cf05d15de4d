//! FMU state of an [`Instance`]: `fmi2GetFMUstate`'s save, a blob's check and
//! `fmi2SetFMUstate`'s atomic restore of the layer's and the model's state (the blob's format
//! is [`crate::fmustate`]).

use super::{Instance, Status};
use crate::fmustate::{self, LayerState};
use crate::model::Model;
use crate::state::Call;

impl<M: Model> Instance<M> {
    fn layer_state(&self) -> LayerState {
        LayerState {
            state: self.state,
            terminated: self.terminated,
            stop_time: self.stop_time,
            experiment_set_up: self.experiment_set_up,
            time: self.time,
            start_time: self.start_time,
            last_successful_time: self.last_successful_time,
        }
    }

    /// Writes the complete instance state into `out` (for
    /// `fmi2GetFMUstate`); `call` names the calling function in logs.
    pub fn save_state(&mut self, call: Call, out: &mut Vec<u8>) -> Status {
        if let Err(s) = self.enter(call) {
            return s;
        }
        let layer = self.layer_state();
        let model = &self.model;
        fmustate::encode(out, self.guid_hash, &layer, |o| model.save_state(o));
        Status::Ok
    }

    /// Checks a blob (header, checksum, GUID hash) without applying it.
    pub fn check_blob(&self, call: Call, blob: &[u8]) -> Status {
        match fmustate::decode(blob, self.guid_hash) {
            Ok(_) => Status::Ok,
            Err(e) => self.refuse(call, format_args!("{e}")),
        }
    }

    /// `fmi2SetFMUstate`: restores layer and model state (atomically: on
    /// any refusal nothing changes).
    pub fn restore_state(&mut self, blob: &[u8]) -> Status {
        let call = Call::SetFMUstate;
        if let Err(s) = self.enter(call) {
            return s;
        }
        let (layer, payload) = match fmustate::decode(blob, self.guid_hash) {
            Ok(x) => x,
            Err(e) => return self.refuse(call, format_args!("{e}")),
        };
        if let Err(e) = self.model.restore_state(payload) {
            // The model contract makes restore atomic; keep our state too.
            return self.model_failed(call, e, false);
        }
        self.state = layer.state;
        self.terminated = layer.terminated;
        self.stop_time = layer.stop_time;
        self.experiment_set_up = layer.experiment_set_up;
        self.time = layer.time;
        self.start_time = layer.start_time;
        self.last_successful_time = layer.last_successful_time;
        self.trace(format_args!(
            "fmi2SetFMUstate: restored state {} at time {}",
            self.state.name(),
            self.time
        ));
        Status::Ok
    }
}
