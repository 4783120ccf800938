//! `smiarc scenarios`: the embedded scenarios, each with what it shows (its `description`,
//! or else the first comment line of its file).

use smiarc_contract::scenario::EMBEDDED;

/// The first comment line of a scenario file, without `#`.
pub fn first_comment(text: &str) -> Option<String> {
    text.lines().next().and_then(|l| l.trim().strip_prefix('#')).map(|c| c.trim().to_string())
}

/// (name, what it shows) of every embedded scenario.
pub fn list() -> Vec<(String, String)> {
    EMBEDDED
        .iter()
        .map(|(name, text)| {
            let desc = smiarc_contract::scenario::parse_scenario(text, &[])
                .ok()
                .map(|sc| sc.description)
                .filter(|d| !d.is_empty())
                .or_else(|| first_comment(text))
                .unwrap_or_default();
            (name.to_string(), desc)
        })
        .collect()
}

/// The listing as text, one scenario a line.
pub fn listing() -> String {
    let l = list();
    let w = l.iter().map(|(n, _)| n.chars().count()).max().unwrap_or(0);
    l.iter().map(|(n, d)| format!("{n:<w$}  {d}\n")).collect()
}
