//! A configuration checked once: what the controller, the tuner and the FMU are built from, so
//! that none of them checks it again.

use super::{ConfigError, ControllerConfig};

/// A configuration [`ControllerConfig::validated`] accepted. It can only be read; to change
/// one, take the configuration out ([`Validated::into_inner`]), change it and validate that: a
/// changed configuration is a new one.
#[derive(Clone, Debug, PartialEq)]
pub struct Validated(ControllerConfig);

impl ControllerConfig {
    /// This configuration, checked ([`ControllerConfig::validate`]).
    pub fn validated(self) -> Result<Validated, ConfigError> {
        self.validate()?;
        Ok(Validated(self))
    }
}

impl Validated {
    /// Parse TOML text and validate it.
    #[cfg(feature = "std")]
    pub fn from_toml(text: &str) -> Result<Validated, ConfigError> {
        ControllerConfig::parse_toml(text)?.validated()
    }

    /// A change of a validated configuration that cannot make it invalid (the caller says
    /// why), taken without validating it again; debug builds check it anyway.
    pub(crate) fn changed(&self, change: impl FnOnce(&mut ControllerConfig)) -> Validated {
        let mut cfg = self.0.clone();
        change(&mut cfg);
        debug_assert!(cfg.validate().is_ok(), "{:?}", cfg.validate());
        Validated(cfg)
    }

    /// The same configuration tracking an external reference (`y_ref[j]`, ...) instead of its
    /// generator's: valid whenever this one is, since no check depends on the reference's source.
    pub fn with_external_reference(&self) -> Validated {
        self.changed(|cfg| cfg.reference = super::ReferenceSource::External)
    }

    /// The configuration, to change (and validate again).
    pub fn into_inner(self) -> ControllerConfig {
        self.0
    }
}

impl core::ops::Deref for Validated {
    type Target = ControllerConfig;

    fn deref(&self) -> &ControllerConfig {
        &self.0
    }
}
