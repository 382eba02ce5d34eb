//! JUnit XML for CI: one test case per scenario × grid point, failed when the point's acceptance
//! thresholds are not met.

use std::fmt::Write as _;

use super::Summary;

/// The JUnit XML of a summary: a `<testsuite>` per scenario, a `<testcase>` per grid point whose
/// `<failure>` message is the list of thresholds not met.
pub fn junit_xml(summary: &Summary) -> String {
    let failures = summary.points.iter().filter(|p| !p.accepted).count();
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    writeln!(out, "<testsuites name=\"celltwin sweep\" tests=\"{}\" failures=\"{failures}\">", summary.points.len()).unwrap();
    let mut scenarios: Vec<&str> = summary.points.iter().map(|p| p.scenario.as_str()).collect();
    scenarios.dedup();
    for name in scenarios {
        let points: Vec<_> = summary.points.iter().filter(|p| p.scenario == name).collect();
        let failed = points.iter().filter(|p| !p.accepted).count();
        writeln!(out, "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failed}\">", escape(name), points.len()).unwrap();
        for p in points {
            let case = format!("point {}: {}", p.point, p.label());
            write!(out, "    <testcase classname=\"celltwin.{}\" name=\"{}\"", escape(name), escape(&case)).unwrap();
            if p.accepted {
                out.push_str("/>\n");
            } else {
                let message = p.problems.join("; ");
                let detail = format!("{} of {} trials succeeded ({} planned)\n{message}", p.successes, p.trials, p.planned);
                writeln!(out, ">\n      <failure type=\"acceptance\" message=\"{}\">{}</failure>\n    </testcase>", escape(&message), escape(&detail)).unwrap();
            }
        }
        out.push_str("  </testsuite>\n");
    }
    out.push_str("</testsuites>\n");
    out
}

/// Escape text for XML attributes and content.
fn escape(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '&' => "&amp;".to_string(),
            '<' => "&lt;".to_string(),
            '>' => "&gt;".to_string(),
            '"' => "&quot;".to_string(),
            '\'' => "&apos;".to_string(),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => String::new(),
            c => c.to_string(),
        })
        .collect()
}
