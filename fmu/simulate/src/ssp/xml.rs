//! The parts of SSP 1.0's `SystemStructure.ssd` and `.ssv` files that a loop of two FMUs uses,
//! read and written with `hard-xml`: one data model for both directions.
//!
//! hard-xml matches tags by their qualified names, so the files use the standard's usual
//! prefixes (`ssd:`, `ssc:`, `ssv:`), as the SSP tools we know write them. Elements and
//! attributes not declared here are skipped when reading.

use hard_xml::{XmlRead, XmlWrite};

/// The namespace of `SystemStructure.ssd` (SSP 1.0).
pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
/// The namespace of the elements SSP's files share (`ssc:Real`, `ssc:Annotation`).
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
/// The namespace of parameter values (`.ssv`, and inline parameter sets).
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The Open Simulation Platform's annotations, in which libcosim reads the step.
pub const NS_OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
/// This project's annotation: what `modelfree simulate` records.
pub const NS_MODELFREE: &str = "urn:modelfree:simulate";

/// The annotation type of the OSP's fixed-step algorithm (libcosim reads its step there).
pub const OSP_ANNOTATION: &str = "com.opensimulationplatform";
/// The annotation type of the variables `modelfree simulate` records.
pub const MODELFREE_ANNOTATION: &str = "org.modelfree.simulate";

/// `<ssd:SystemStructureDescription>`: the root of `SystemStructure.ssd`.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:SystemStructureDescription")]
pub struct Ssd {
    #[xml(attr = "xmlns:ssc")]
    pub xmlns_ssc: Option<String>,
    #[xml(attr = "xmlns:ssd")]
    pub xmlns_ssd: Option<String>,
    #[xml(attr = "xmlns:ssv")]
    pub xmlns_ssv: Option<String>,
    #[xml(attr = "xmlns:osp")]
    pub xmlns_osp: Option<String>,
    #[xml(attr = "xmlns:modelfree")]
    pub xmlns_modelfree: Option<String>,
    /// "1.0".
    #[xml(attr = "version")]
    pub version: String,
    #[xml(attr = "name")]
    pub name: String,
    #[xml(attr = "generationTool")]
    pub generation_tool: Option<String>,
    #[xml(child = "ssd:System")]
    pub system: System,
    #[xml(child = "ssd:DefaultExperiment")]
    pub default_experiment: Option<DefaultExperiment>,
}

/// `<ssd:System>`: the components and their connections.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:System")]
pub struct System {
    #[xml(attr = "name")]
    pub name: String,
    #[xml(child = "ssd:Elements")]
    pub elements: Option<Elements>,
    #[xml(child = "ssd:Connections")]
    pub connections: Option<Connections>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Elements")]
pub struct Elements {
    #[xml(child = "ssd:Component")]
    pub components: Vec<Component>,
}

/// The MIME type of an FMU component (SSP 1.0's default for `type`).
pub const FMU_TYPE: &str = "application/x-fmu-sharedlibrary";

/// `<ssd:Component>`: one FMU, its connectors and its parameter values.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Component")]
pub struct Component {
    #[xml(attr = "name")]
    pub name: String,
    /// The MIME type ([`FMU_TYPE`] when absent).
    #[xml(attr = "type")]
    pub kind: Option<String>,
    /// Where the FMU is: a path relative to the SSP's root (`resources/plant.fmu`).
    #[xml(attr = "source")]
    pub source: String,
    #[xml(attr = "implementation")]
    pub implementation: Option<String>,
    #[xml(child = "ssd:Connectors")]
    pub connectors: Option<Connectors>,
    #[xml(child = "ssd:ParameterBindings")]
    pub parameter_bindings: Option<ParameterBindings>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Connectors")]
pub struct Connectors {
    #[xml(child = "ssd:Connector")]
    pub connectors: Vec<Connector>,
}

/// `<ssd:Connector>`: one variable of a component's FMU.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Connector")]
pub struct Connector {
    #[xml(attr = "name")]
    pub name: String,
    /// `input`, `output`, `parameter`, `calculatedParameter` (the FMU variable's causality).
    #[xml(attr = "kind")]
    pub kind: String,
    #[xml(
        child = "ssc:Real",
        child = "ssc:Integer",
        child = "ssc:Boolean",
        child = "ssc:String"
    )]
    pub ty: Option<ConnectorType>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
pub enum ConnectorType {
    #[xml(tag = "ssc:Real")]
    Real(RealType),
    #[xml(tag = "ssc:Integer")]
    Integer(IntegerType),
    #[xml(tag = "ssc:Boolean")]
    Boolean(BooleanType),
    #[xml(tag = "ssc:String")]
    String(StringType),
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssc:Real")]
pub struct RealType {}
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssc:Integer")]
pub struct IntegerType {}
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssc:Boolean")]
pub struct BooleanType {}
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssc:String")]
pub struct StringType {}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:ParameterBindings")]
pub struct ParameterBindings {
    #[xml(child = "ssd:ParameterBinding")]
    pub bindings: Vec<ParameterBinding>,
}

/// `<ssd:ParameterBinding>`: parameter values given inline or in an `.ssv` file (`source`).
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:ParameterBinding")]
pub struct ParameterBinding {
    /// An `.ssv` file, relative to the SSP's root; absent: the values are inline.
    #[xml(attr = "source")]
    pub source: Option<String>,
    /// A prefix the parameter names carry, removed to get the connector's name.
    #[xml(attr = "prefix")]
    pub prefix: Option<String>,
    #[xml(child = "ssd:ParameterValues")]
    pub values: Option<ParameterValues>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:ParameterValues")]
pub struct ParameterValues {
    #[xml(child = "ssv:ParameterSet")]
    pub set: Option<ParameterSet>,
}

/// `<ssv:ParameterSet>`: the root of an `.ssv` file, or an inline parameter set.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:ParameterSet")]
pub struct ParameterSet {
    /// Declared on the root of an `.ssv` file only.
    #[xml(attr = "xmlns:ssv")]
    pub xmlns_ssv: Option<String>,
    /// "1.0".
    #[xml(attr = "version")]
    pub version: String,
    #[xml(attr = "name")]
    pub name: String,
    #[xml(child = "ssv:Parameters")]
    pub parameters: Option<Parameters>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:Parameters")]
pub struct Parameters {
    #[xml(child = "ssv:Parameter")]
    pub parameters: Vec<Parameter>,
}

/// `<ssv:Parameter>`: a name and a typed value.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:Parameter")]
pub struct Parameter {
    #[xml(attr = "name")]
    pub name: String,
    #[xml(child = "ssv:Real", child = "ssv:Integer", child = "ssv:Boolean")]
    pub value: Option<Value>,
}

/// A parameter's value, in its type's element. The value stays text here, so that the reader
/// can name the parameter when it is no number.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
pub enum Value {
    #[xml(tag = "ssv:Real")]
    Real(RealValue),
    #[xml(tag = "ssv:Integer")]
    Integer(IntegerValue),
    #[xml(tag = "ssv:Boolean")]
    Boolean(BooleanValue),
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:Real")]
pub struct RealValue {
    #[xml(attr = "value")]
    pub value: String,
}
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:Integer")]
pub struct IntegerValue {
    #[xml(attr = "value")]
    pub value: String,
}
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssv:Boolean")]
pub struct BooleanValue {
    #[xml(attr = "value")]
    pub value: String,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Connections")]
pub struct Connections {
    #[xml(child = "ssd:Connection")]
    pub connections: Vec<Connection>,
}

/// `<ssd:Connection>`: an output connector feeds an input connector. An absent element
/// names the system itself.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Connection")]
pub struct Connection {
    #[xml(attr = "startElement")]
    pub start_element: Option<String>,
    #[xml(attr = "startConnector")]
    pub start_connector: String,
    #[xml(attr = "endElement")]
    pub end_element: Option<String>,
    #[xml(attr = "endConnector")]
    pub end_connector: String,
}

/// `<ssd:DefaultExperiment>`: the horizon, and the step in an annotation.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:DefaultExperiment")]
pub struct DefaultExperiment {
    /// Start time (s).
    #[xml(attr = "startTime")]
    pub start_time: Option<f64>,
    /// Stop time (s).
    #[xml(attr = "stopTime")]
    pub stop_time: Option<f64>,
    #[xml(child = "ssd:Annotations")]
    pub annotations: Option<Annotations>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssd:Annotations")]
pub struct Annotations {
    #[xml(child = "ssc:Annotation")]
    pub annotations: Vec<Annotation>,
}

/// `<ssc:Annotation>`: one tool's information, one element.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "ssc:Annotation")]
pub struct Annotation {
    /// Reverse domain name of the annotation's owner ([`OSP_ANNOTATION`],
    /// [`MODELFREE_ANNOTATION`]).
    #[xml(attr = "type")]
    pub kind: String,
    #[xml(child = "osp:Algorithm", child = "modelfree:Outputs")]
    pub body: Option<AnnotationBody>,
}

#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
pub enum AnnotationBody {
    #[xml(tag = "osp:Algorithm")]
    Osp(OspAlgorithm),
    #[xml(tag = "modelfree:Outputs")]
    Outputs(Outputs),
}

/// `<osp:Algorithm>`: the master algorithm, as the Open Simulation Platform describes it.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "osp:Algorithm")]
pub struct OspAlgorithm {
    #[xml(child = "osp:FixedStepAlgorithm")]
    pub fixed_step: Option<FixedStep>,
}

/// `<osp:FixedStepAlgorithm>`: a fixed communication step.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "osp:FixedStepAlgorithm")]
pub struct FixedStep {
    /// The communication step (s).
    #[xml(attr = "baseStepSize")]
    pub base_step_size: f64,
}

/// `<modelfree:Outputs>`: the variables `modelfree simulate` records, when not its default.
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "modelfree:Outputs")]
pub struct Outputs {
    #[xml(child = "modelfree:Output")]
    pub outputs: Vec<Output>,
}

/// `<modelfree:Output>`: one recorded variable, qualified (`plant.y[1]`).
#[derive(XmlRead, XmlWrite, Clone, Debug, PartialEq)]
#[xml(tag = "modelfree:Output")]
pub struct Output {
    #[xml(attr = "name")]
    pub name: String,
}
