//! `paper-sim --doc` and `frontier --doc`: the generated tables of docs/results.md come from
//! the commands' own output, so that the page cannot drift from what the binary prints (tests
//! hold it).

use eps_design::lmi::delay_dependent::Saturation;

/// The sections of the page, by heading, and the generated results.md section each one is.
pub const SECTIONS: [(&str, &str); 3] = [
    ("### Designs (from `paper-sim`)", "## Designs"),
    ("### All runs (from `paper-sim`)", "## Runs"),
    ("### Sampling-rate table (from `paper-sim`)", "## Sampling-rate study"),
];

/// The body under `heading` (to the next heading of level 2 or 3, or the end), trimmed.
pub fn section<'a>(text: &'a str, heading: &str) -> Option<&'a str> {
    let start = text.find(&format!("{heading}\n"))? + heading.len();
    let rest = &text[start..];
    let end = [rest.find("\n## "), rest.find("\n### ")].into_iter().flatten().min();
    Some(rest[..end.unwrap_or(rest.len())].trim_matches('\n'))
}

/// Where on the page a frontier of one way the current limit enters goes: its section (the
/// page's heading and frontier.md's) and its figure's file name in figures/.
pub struct FrontierPage {
    pub section: [(&'static str, &'static str); 1],
    pub figure: &'static str,
}

/// The page's place for the frontier certified with `saturation`.
pub fn frontier_page(saturation: Saturation) -> FrontierPage {
    let (heading, figure) = match saturation {
        Saturation::Excluded => {
            ("### Delay-dependent frontier (from `ctrl-proc frontier`)", "frontier.png")
        }
        Saturation::Sector => (
            "### Delay-dependent frontier, saturating law (from `ctrl-proc frontier --saturation sector`)",
            "frontier_sector.png",
        ),
    };
    FrontierPage { section: [(heading, "## Frontier")], figure }
}

/// `doc` with each of [`SECTIONS`] replaced by the generated section of `results`; an error
/// names a heading that one of the two lacks.
pub fn update(doc: &str, results: &str) -> Result<String, String> {
    update_sections(doc, results, &SECTIONS)
}

/// `doc` with each (page heading, generated heading) of `sections` replaced by the generated
/// section of `results`.
pub fn update_sections(
    doc: &str,
    results: &str,
    sections: &[(&str, &str)],
) -> Result<String, String> {
    let mut out = doc.to_string();
    for &(page, generated) in sections {
        let body = section(results, generated)
            .ok_or_else(|| format!("paper-sim's results.md has no '{generated}'"))?;
        let old = section(&out, page).ok_or_else(|| format!("no section '{page}'"))?;
        let at = out.find(&format!("{page}\n")).unwrap_or(0) + page.len();
        let old_start = at + out[at..].find(old).unwrap_or(0);
        out.replace_range(old_start..old_start + old.len(), body);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_generated_sections_change() {
        let doc = "# R\n\nprose 1\n\n### Designs (from `paper-sim`)\n\nold d\n\n### All runs (from `paper-sim`)\n\nold r\n\n### Sampling-rate table (from `paper-sim`)\n\nold s\n";
        let gen =
            "# P\n\n## Designs\n\nnew d\n\n## Runs\n\nnew r\n\n## Sampling-rate study\n\nnew s\n";
        let out = update(doc, gen).unwrap();
        assert_eq!(out, doc.replace("old", "new"));
        assert_eq!(update(&out, gen).unwrap(), out, "idempotent");
        assert!(update("# nothing\n", gen).unwrap_err().contains("no section"));
    }
}
