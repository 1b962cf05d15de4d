//! `documentation/index.html`: the variables in groups, one table each, and free-form sections.
//!
//! One self-contained page (no external style sheet, script or font: an FMU is opened from its
//! archive, often offline) laid out for reading in a window 1024 px wide: the tables have a fixed
//! layout, so that a long description or name wraps inside its column instead of widening the
//! page, and preformatted sections wrap their long lines.

use std::fmt::Write as _;

use crate::info::ModelInfo;
use crate::variable::{Causality, Start, Variability, Variable, VariableTable};
use crate::xml::{escape_xml, fmt_f64};

/// A caller-provided section of the documentation page. `body_html` is
/// inserted as is (the caller is responsible for it being valid HTML);
/// use [`DocSection::text`] to have plain text escaped into paragraphs.
#[derive(Debug, Clone, PartialEq)]
pub struct DocSection {
    pub title: String,
    pub body_html: String,
}

impl DocSection {
    /// A section from plain text: escaped, blank lines separate paragraphs.
    pub fn text(title: impl Into<String>, text: &str) -> Self {
        let mut body = String::new();
        for para in text.split("\n\n") {
            let p = para.trim();
            if !p.is_empty() {
                let _ = writeln!(body, "<p>{}</p>", html_escape(p));
            }
        }
        DocSection {
            title: title.into(),
            body_html: body,
        }
    }

    /// A section holding a `<pre>` block (e.g. a configuration file).
    pub fn preformatted(title: impl Into<String>, text: &str) -> Self {
        DocSection {
            title: title.into(),
            body_html: format!("<pre>{}</pre>\n", html_escape(text)),
        }
    }
}

/// A group of variables on the documentation page: a heading, one sentence on what its
/// variables are, and the variables' names in the order they are listed.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableGroup {
    /// The heading, e.g. "Inputs".
    pub title: String,
    /// Plain text under the heading (may be empty).
    pub note: String,
    /// Names of variables of the table.
    pub names: Vec<String>,
}

/// The standard groups, in page order: causality and variability as FMI 2.0 defines them, and
/// what a user of the FMU does with such a variable.
const STANDARD: [(&str, &str); 7] = [
    ("Inputs", "Set by the master at every communication point, before the FMU's outputs are read."),
    ("Outputs", "Computed by the FMU: read them after setting the inputs of the same instant."),
    ("Tunable parameters", "Set before initialisation, or changed between steps: a change takes effect at the next step."),
    ("Fixed parameters", "Set before initialisation (up to fmi2ExitInitializationMode), fixed afterwards."),
    ("Calculated parameters", "Computed by the FMU from the parameters at initialisation; read-only."),
    ("Local variables", "Internal values the FMU exposes for inspection; read-only."),
    ("Independent variable", "The time of the simulation."),
];

/// Index into [`STANDARD`] of a variable's group.
fn standard_group(v: &Variable) -> usize {
    match (v.causality, v.variability) {
        (Causality::Input, _) => 0,
        (Causality::Output, _) => 1,
        (Causality::Parameter, Variability::Tunable) => 2,
        (Causality::Parameter, _) => 3,
        (Causality::CalculatedParameter, _) => 4,
        (Causality::Local, _) => 5,
        (Causality::Independent, _) => 6,
    }
}

impl VariableGroup {
    /// A group of the named variables.
    pub fn new(title: impl Into<String>, note: impl Into<String>, names: Vec<String>) -> Self {
        VariableGroup {
            title: title.into(),
            note: note.into(),
            names,
        }
    }

    /// The standard groups, from each variable's causality and variability: inputs, outputs,
    /// tunable parameters, fixed parameters, calculated parameters, local variables, the
    /// independent variable; each in the table's order, empty groups left out.
    pub fn standard(table: &VariableTable) -> Vec<VariableGroup> {
        let mut names: [Vec<String>; STANDARD.len()] = Default::default();
        for v in table.iter() {
            names[standard_group(v)].push(v.name.clone());
        }
        STANDARD
            .iter()
            .zip(names)
            .filter(|(_, n)| !n.is_empty())
            .map(|(&(title, note), n)| VariableGroup::new(title, note, n))
            .collect()
    }
}

/// HTML text escaping (newlines kept as is).
fn html_escape(s: &str) -> String {
    escape_xml(s).replace("&#10;", "\n").replace("&#9;", "\t")
}

/// A number as a reader wants it: ±f64::MAX, the finite stand-in for "no bound", by name.
fn number(x: f64) -> String {
    if x.abs() == f64::MAX {
        let sign = if x < 0.0 { "\u{2212}" } else { "" };
        format!(
            "<abbr title=\"{}, the largest finite double\">{sign}DBL_MAX</abbr>",
            fmt_f64(x)
        )
    } else {
        fmt_f64(x)
    }
}

fn start_text(v: &Variable) -> String {
    match &v.start {
        None => String::new(),
        Some(Start::Real(x)) => number(*x),
        Some(Start::Integer(i)) => i.to_string(),
        Some(Start::Boolean(b)) => b.to_string(),
        Some(Start::String(s)) => html_escape(&format!("\"{s}\"")),
    }
}

fn range_text(v: &Variable) -> String {
    match (v.min, v.max) {
        (Some(a), Some(b)) => format!("{} to {}", number(a), number(b)),
        (Some(a), None) => format!("\u{2265} {}", number(a)),
        (None, Some(b)) => format!("\u{2264} {}", number(b)),
        (None, None) => String::new(),
    }
}

/// `id` attribute for a heading: its title in lower case, runs of other characters as one `-`,
/// made unique on the page by a number.
fn anchor(title: &str, used: &mut Vec<String>) -> String {
    let mut id = String::new();
    for c in title.chars() {
        if c.is_ascii_alphanumeric() {
            id.push(c.to_ascii_lowercase());
        } else if !id.is_empty() && !id.ends_with('-') {
            id.push('-');
        }
    }
    let base = match id.trim_end_matches('-') {
        "" => "section".to_string(),
        s => s.to_string(),
    };
    let mut id = base.clone();
    let mut n = 2;
    while used.contains(&id) {
        id = format!("{base}-{n}");
        n += 1;
    }
    used.push(id.clone());
    id
}

/// The page's style: a column of text at most 60 rem (960 px) wide, tables as wide as it with a
/// fixed layout so that their cells wrap.
const STYLE: &str = "*,*::before,*::after{box-sizing:border-box}\
body{font:16px/1.45 system-ui,-apple-system,\"Segoe UI\",Roboto,\"Helvetica Neue\",Arial,sans-serif;\
color:#1d1d1f;background:#fff;max-width:60rem;margin:0 auto;padding:1rem 1.5rem 3rem}\
h1{font-size:1.75rem;margin:.5rem 0 .25rem}\
h2{font-size:1.3rem;margin:2.2rem 0 .3rem;padding-bottom:.2rem;border-bottom:1px solid #d0d0d5}\
h2 .count{font-size:.95rem;font-weight:normal;color:#6e6e73}\
p{margin:.4rem 0;overflow-wrap:anywhere}p.note{color:#55555a;margin:0 0 .6rem}\
nav{background:#f5f5f7;border-radius:6px;padding:.5rem 1rem;margin:1rem 0}\
nav ul{margin:.3rem 0;padding-left:1.2rem;columns:2}nav li{break-inside:avoid}\
a{color:#0b5cad}\
table{width:100%;border-collapse:collapse;table-layout:fixed;font-size:.9rem}\
th,td{text-align:left;vertical-align:top;padding:.35rem .5rem;border-bottom:1px solid #e3e3e8;overflow-wrap:anywhere}\
thead th{background:#f5f5f7;border-bottom:2px solid #c7c7cc;font-weight:600}\
col.name{width:27%}col.unit{width:7%}col.start{width:12%}col.range{width:15%}\
code,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,\"DejaVu Sans Mono\",monospace}\
td code{font-size:.95em}.meta{display:block;color:#6e6e73;font-size:.8rem}\
abbr{text-decoration:none;border-bottom:1px dotted #999}\
pre{background:#f5f5f7;padding:.75rem;border-radius:6px;font-size:.82rem;white-space:pre-wrap;overflow-wrap:anywhere}";

/// The optional columns of a group's table: (class, heading, cell of a variable).
type Column = (&'static str, &'static str, fn(&Variable) -> String);

const COLUMNS: [Column; 3] = [
    ("unit", "Unit", |v| {
        html_escape(v.unit.as_deref().unwrap_or(""))
    }),
    ("start", "Start", start_text),
    ("range", "Range", range_text),
];

/// One group's table; a column empty for every variable of the group is left out, so that the
/// descriptions get its width.
fn group_table(o: &mut String, vars: &[&Variable]) {
    let cols: Vec<&Column> = COLUMNS
        .iter()
        .filter(|(_, _, cell)| vars.iter().any(|v| !cell(v).is_empty()))
        .collect();
    o.push_str("<table>\n<colgroup><col class=\"name\">");
    for (class, _, _) in &cols {
        let _ = write!(o, "<col class=\"{class}\">");
    }
    o.push_str("<col></colgroup>\n<thead><tr><th>Name</th>");
    for (_, head, _) in &cols {
        let _ = write!(o, "<th>{head}</th>");
    }
    o.push_str("<th>Description</th></tr></thead>\n<tbody>\n");
    for v in vars {
        let _ = write!(
            o,
            "<tr><td><code>{}</code><span class=\"meta\">{} {}, {}, vr {}</span></td>",
            html_escape(&v.name),
            v.scalar_type.xml_name(),
            v.causality.xml_name(),
            v.variability.xml_name(),
            v.value_reference,
        );
        for (_, _, cell) in &cols {
            let _ = write!(o, "<td>{}</td>", cell(v));
        }
        let _ = writeln!(o, "<td>{}</td></tr>", html_escape(&v.description));
    }
    o.push_str("</tbody>\n</table>\n");
}

fn section(o: &mut String, s: &DocSection, id: &str) {
    let _ = writeln!(o, "<h2 id=\"{id}\">{}</h2>", html_escape(&s.title));
    o.push_str(&s.body_html);
    if !s.body_html.ends_with('\n') {
        o.push('\n');
    }
}

/// [`write_documentation_page`] with the standard groups ([`VariableGroup::standard`]).
pub fn write_documentation_html(
    info: &ModelInfo,
    table: &VariableTable,
    extra_sections: &[DocSection],
) -> String {
    write_documentation_page(
        info,
        table,
        &VariableGroup::standard(table),
        &[],
        extra_sections,
    )
}

/// Writes a self-contained HTML page: model name and description, a list of contents, the
/// `intro` sections, one table per group of variables (name with type, causality, variability
/// and value reference; unit, start and range, each where some variable of the group has one;
/// description), then the other sections, in order. A variable that no
/// group names is listed under "Other variables", so that every variable is on the page; a
/// name that is not in the table is left out. Deterministic.
pub fn write_documentation_page(
    info: &ModelInfo,
    table: &VariableTable,
    groups: &[VariableGroup],
    intro: &[DocSection],
    extra_sections: &[DocSection],
) -> String {
    let mut groups: Vec<VariableGroup> = groups.to_vec();
    let others: Vec<String> = table
        .iter()
        .filter(|v| !groups.iter().any(|g| g.names.contains(&v.name)))
        .map(|v| v.name.clone())
        .collect();
    if !others.is_empty() {
        groups.push(VariableGroup::new("Other variables", "", others));
    }
    let lists: Vec<Vec<&Variable>> = groups
        .iter()
        .map(|g| g.names.iter().filter_map(|n| table.by_name(n)).collect())
        .collect();
    let mut used = Vec::new();
    let intro_ids: Vec<String> = intro.iter().map(|s| anchor(&s.title, &mut used)).collect();
    let group_ids: Vec<String> = groups.iter().map(|g| anchor(&g.title, &mut used)).collect();
    let section_ids: Vec<String> = extra_sections
        .iter()
        .map(|s| anchor(&s.title, &mut used))
        .collect();

    let mut o = String::new();
    let title = html_escape(&info.model_name);
    o.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    o.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(o, "<title>{title}</title>");
    let _ = writeln!(o, "<style>{STYLE}</style>\n</head>\n<body>");
    let _ = writeln!(o, "<h1>{title}</h1>");
    if !info.description.is_empty() {
        let _ = writeln!(o, "<p>{}</p>", html_escape(&info.description));
    }
    let _ = writeln!(
        o,
        "<p>FMI 2.0 co-simulation, model identifier <code>{}</code>, {} variables.</p>",
        html_escape(&info.model_identifier),
        table.len()
    );
    o.push_str("<nav><strong>Contents</strong>\n<ul>\n");
    for (s, id) in intro.iter().zip(&intro_ids) {
        let _ = writeln!(
            o,
            "<li><a href=\"#{id}\">{}</a></li>",
            html_escape(&s.title)
        );
    }
    for ((g, id), vars) in groups.iter().zip(&group_ids).zip(&lists) {
        let _ = writeln!(
            o,
            "<li><a href=\"#{id}\">{}</a> ({})</li>",
            html_escape(&g.title),
            vars.len()
        );
    }
    for (s, id) in extra_sections.iter().zip(&section_ids) {
        let _ = writeln!(
            o,
            "<li><a href=\"#{id}\">{}</a></li>",
            html_escape(&s.title)
        );
    }
    o.push_str("</ul>\n</nav>\n");
    for (s, id) in intro.iter().zip(&intro_ids) {
        section(&mut o, s, id);
    }
    for ((g, id), vars) in groups.iter().zip(&group_ids).zip(&lists) {
        let _ = writeln!(
            o,
            "<h2 id=\"{id}\">{} <span class=\"count\">({})</span></h2>",
            html_escape(&g.title),
            vars.len()
        );
        if !g.note.is_empty() {
            let _ = writeln!(o, "<p class=\"note\">{}</p>", html_escape(&g.note));
        }
        group_table(&mut o, vars);
    }
    for (s, id) in extra_sections.iter().zip(&section_ids) {
        section(&mut o, s, id);
    }
    o.push_str("</body>\n</html>\n");
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variable::ScalarType;

    fn table() -> VariableTable {
        let mut t = VariableTable::new();
        t.add(Variable::real_input("y<1>", 1, 0.5).with_unit("m"))
            .unwrap();
        t.add(Variable::real_output("u", 3)).unwrap();
        t.add(Variable::real_parameter("gain", 2, Variability::Tunable, 2.0).with_max(10.0))
            .unwrap();
        t.add(
            Variable::real_parameter("u_max", 4, Variability::Fixed, f64::MAX)
                .with_min(-f64::MAX)
                .with_max(f64::MAX),
        )
        .unwrap();
        t
    }

    #[test]
    fn lists_variables_in_standard_groups_and_sections() {
        let t = table();
        let info = ModelInfo::new("M & N", "m");
        let sections = [
            DocSection::text("Settings", "a < b\n\nsecond"),
            DocSection::preformatted("config.toml", "x = \"<y>\"\n"),
        ];
        let h = write_documentation_html(&info, &t, &sections);
        assert!(h.contains("<title>M &amp; N</title>"));
        assert!(h.contains(
            "<code>y&lt;1&gt;</code><span class=\"meta\">Real input, continuous, vr 1</span>"
        ));
        assert!(h.contains("<td>\u{2264} 10.0</td>"));
        assert!(h.contains("<p>a &lt; b</p>\n<p>second</p>"));
        assert!(h.contains("<pre>x = &quot;&lt;y&gt;&quot;\n</pre>"));
        // Each group under its heading, in the standard order, in the table of contents too.
        let heads: Vec<usize> = [
            "Inputs",
            "Outputs",
            "Tunable parameters",
            "Fixed parameters",
        ]
        .iter()
        .map(|t| {
            h.find(&format!("\">{t} <span class=\"count\">(1)</span></h2>"))
                .unwrap()
        })
        .collect();
        assert!(heads.windows(2).all(|w| w[0] < w[1]), "{heads:?}");
        assert!(h.contains("<li><a href=\"#tunable-parameters\">Tunable parameters</a> (1)</li>"));
        assert!(h.contains("<li><a href=\"#config-toml\">config.toml</a></li>"));
        assert!(h.find("<code>gain</code>").unwrap() > heads[2]);
        assert!(!h.contains("Calculated parameters"));
        // The outputs have no unit, start or range: their table has no such columns.
        let outputs = &h[heads[1]..heads[2]];
        assert!(outputs.contains("<thead><tr><th>Name</th><th>Description</th></tr></thead>"));
        assert!(h[heads[0]..heads[1]].contains("<th>Unit</th><th>Start</th><th>Description</th>"));
        // The stand-in for "no bound" by name, its value kept in the tooltip.
        assert!(h.contains("\u{2212}DBL_MAX</abbr> to <abbr title=\"1.7976931348623157e308"));
        // Self-contained: nothing is fetched.
        for outside in ["<link", "<script", "src=", "@import", "url("] {
            assert!(!h.contains(outside), "{outside}");
        }
        assert_eq!(h, write_documentation_html(&info, &t, &sections));
    }

    #[test]
    fn a_caller_groups_the_variables_and_none_is_lost() {
        let t = table();
        let groups = [
            VariableGroup::new("Gains", "what the loop multiplies by", vec!["gain".into()]),
            VariableGroup::new("Gains", "", vec!["u".into(), "not-there".into()]),
        ];
        let intro = [DocSection::text("Gains", "first")];
        let h = write_documentation_page(&ModelInfo::new("m", "m"), &t, &groups, &intro, &[]);
        // The introduction comes before the variables, in the contents too.
        assert!(h.contains(
            "<li><a href=\"#gains\">Gains</a></li>\n<li><a href=\"#gains-2\">Gains</a> (1)</li>"
        ));
        assert!(h.contains("<h2 id=\"gains\">Gains</h2>\n<p>first</p>\n<h2 id=\"gains-2\">"));
        assert!(h.contains("<h2 id=\"gains-2\">Gains <span class=\"count\">(1)</span></h2>\n<p class=\"note\">what the loop multiplies by</p>"));
        // Headings of one title get distinct anchors; a name not in the table is left out.
        assert!(
            h.contains("<h2 id=\"gains-3\">Gains <span class=\"count\">(1)</span></h2>\n<table>")
        );
        assert!(!h.contains("not-there"));
        let other = h
            .find("<h2 id=\"other-variables\">Other variables <span class=\"count\">(2)</span>")
            .unwrap();
        assert!(
            h[other..].contains("<code>y&lt;1&gt;</code>")
                && h[other..].contains("<code>u_max</code>")
        );
        assert!(h.contains(
            "<p>FMI 2.0 co-simulation, model identifier <code>m</code>, 4 variables.</p>"
        ));
    }

    #[test]
    fn every_causality_has_a_standard_group() {
        let mut t = VariableTable::new();
        let kinds = [
            (Causality::CalculatedParameter, Variability::Fixed, "c"),
            (Causality::Local, Variability::Continuous, "l"),
            (Causality::Independent, Variability::Continuous, "time"),
        ];
        for (vr, (c, v, n)) in kinds.into_iter().enumerate() {
            t.add(Variable::new(n, vr as u32, ScalarType::Real, c, v))
                .unwrap();
        }
        let g = VariableGroup::standard(&t);
        let titles: Vec<&str> = g.iter().map(|g| g.title.as_str()).collect();
        assert_eq!(
            titles,
            [
                "Calculated parameters",
                "Local variables",
                "Independent variable"
            ]
        );
        assert!(g.iter().all(|g| g.names.len() == 1 && !g.note.is_empty()));
    }
}
