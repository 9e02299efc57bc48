//! Text as the figures print it: panel headings as the paper's, `w` shown as ω, legend labels,
//! and the names of series roles and SVG ids.

use crate::figure::{Figure, Panel, Series, SeriesRole};

/// Legend text of a series: the paper's key, with "isolated" said for isolated branches.
pub fn legend_label(series: &Series) -> String {
    if series.role == SeriesRole::Isolated && !series.label.to_lowercase().contains("isolated") {
        format!("{} (isolated branch)", series.label)
    } else {
        series.label.clone()
    }
}

/// Panel title as the paper prints it under a figure: `Fig. 8(b) Xc/Fe` becomes `(b) Xc/Fe`.
/// Named panels (`Fig. 4, Table 2: ...`) keep their name without the figure number; the first
/// word after the panel letter starts with a capital (`(b′) Loss angle`), symbols stay as given.
pub fn panel_heading(fig: &Figure, panel: &Panel) -> String {
    let t = panel.title.trim();
    if let Some(rest) = t.strip_prefix(fig.title.trim()) {
        let rest = rest.trim_start_matches([',', ':', ';', ' ']).trim();
        if !rest.is_empty() {
            return display_text(&capitalised(rest));
        }
    }
    let t = if t.starts_with('(') || panel.id.is_empty() { t.to_string() } else { format!("({}) {}", panel.id, t) };
    display_text(&capitalised(&t))
}

/// `(b) loss angle of ...` -> `(b) Loss angle of ...`: only a plain lowercase word of three or
/// more letters (not a symbol such as `k_u(X)` or `w`).
fn capitalised(t: &str) -> String {
    let (head, body) = match t.strip_prefix('(').and_then(|r| r.find(") ").map(|i| i + 3)) {
        Some(i) => (&t[..i], &t[i..]),
        None => ("", t),
    };
    let word: String = body.chars().take_while(|c| !c.is_whitespace()).collect();
    let plain = word.chars().count() >= 3 && word.chars().all(|c| c.is_ascii_lowercase());
    if !plain || body.len() == word.len() {
        return t.to_string();
    }
    let mut c = body.chars();
    let first = c.next().map(|f| f.to_ascii_uppercase()).unwrap_or_default();
    format!("{head}{first}{}", c.as_str())
}

/// Text as a reader sees it: the frequency symbol `w` of the ASCII labels (`K(w, X)`,
/// `cos wt`, `G(w, X)`, `dG/dw`) as ω. Data files keep the labels as they are.
pub fn display_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        match word.as_str() {
            "w" => out.push('ω'),
            "wt" => out.push_str("ωt"),
            "dw" => out.push_str("dω"),
            _ => out.push_str(word),
        }
        word.clear();
    };
    // A word after a `.` is part of a name (`engine.w`, a mount axis), not the symbol.
    let mut after_dot = false;
    for c in text.chars() {
        if c.is_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            if after_dot {
                out.push_str(&word);
                word.clear();
            } else {
                flush(&mut word, &mut out);
            }
            after_dot = c == '.';
            out.push(c);
        }
    }
    if after_dot {
        out.push_str(&word);
    } else {
        flush(&mut word, &mut out);
    }
    out
}

pub(super) fn role_name(role: SeriesRole) -> String {
    serde_json::to_value(role).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

/// An SVG-safe id fragment.
pub(super) fn svg_id(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::Axis;

    #[test]
    fn panel_headings_drop_the_figure_number() {
        let p = Panel {
            id: "b".into(),
            title: "Fig. 8(b) Xc/Fe".into(),
            x: Axis { label: "f".into(), unit: "Hz".into(), range: [0.0, 1.0], log: false },
            y: Axis { label: "y".into(), unit: "".into(), range: [0.0, 1.0], log: false },
            series: vec![],
            x_is_frequency: true,
        };
        let fig = Figure {
            id: "fig8".into(),
            title: "Fig. 8".into(),
            caption: String::new(),
            panels: vec![],
            level_sets: vec![],
            markdown: String::new(),
            summary: serde_json::Value::Null,
            warnings: vec![],
            checks: Vec::new(),
        };
        assert_eq!(panel_heading(&fig, &p), "(b) Xc/Fe");
        let named = Panel { title: "Fig. 8, Table 2: polynomial coefficients".into(), ..p.clone() };
        assert_eq!(panel_heading(&fig, &named), "Table 2: polynomial coefficients");
        let lower = Panel { title: "Fig. 8(b′) loss angle of K(w, X)".into(), ..p.clone() };
        assert_eq!(panel_heading(&fig, &lower), "(b′) Loss angle of K(ω, X)");
        let symbol = Panel { title: "Fig. 8(a) k_u(X)".into(), ..p };
        assert_eq!(panel_heading(&fig, &symbol), "(a) k_u(X)");
    }

    #[test]
    fn omega_only_where_it_stands_alone() {
        assert_eq!(display_text("f_e = Fe cos wt, G(w, X) = F, dG/dw = 0"), "f_e = Fe cos ωt, G(ω, X) = F, dG/dω = 0");
        assert_eq!(display_text("with the inertia track; wt%"), "with the inertia track; ωt%");
        // a mount axis keeps its name
        assert_eq!(display_text("X engine.w at w = 5"), "X engine.w at ω = 5");
        assert_eq!(display_text("(a) X of mount.w"), "(a) X of mount.w");
    }
}
