//! The FRF file: CSV, read and written here.
//!
//! ```text
//! freq_hz,y_u_re,y_u_im,y_u_var,y_u_coherence
//! 1.953125,0.99871,-0.01228,1.2e-6,0.99998
//! ```
//!
//! A header row, then one row per frequency (increasing, Hz). Per output/input pair `OUT_IN`:
//! `OUT_IN_re`, `OUT_IN_im` (the complex response), optionally `OUT_IN_var` (the variance
//! `E|Ĝ − G|²`) and `OUT_IN_coherence`. Instead of `re`/`im` a reader also accepts
//! `OUT_IN_mag_db` (`20 log₁₀|G|`) and `OUT_IN_phase_deg`; a SISO file may drop the `OUT_IN_`
//! prefix (`freq_hz,re,im`, channel names `y` and `u`). Names may contain underscores: the split
//! of each `OUT_IN` into output and input is the one that makes the pairs a full product of
//! outputs and inputs. Blank lines and lines starting with `#` are skipped. The writer puts
//! outputs in order, inputs in order within each output, and every number in its shortest form
//! that reads back to the same `f64`.

use super::{FrequencyError, Frf};
use faer::c64;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

/// The column suffixes a reader knows, longest first so `_mag_db` is not taken for something else.
const SUFFIXES: [&str; 6] = ["coherence", "phase_deg", "mag_db", "var", "re", "im"];

/// The FRF as CSV text (see the module docs).
pub fn write_frf(frf: &Frf) -> String {
    let mut out = String::from("freq_hz");
    let (p, m) = (frf.n_outputs(), frf.n_inputs());
    for o in &frf.output_names {
        for i in &frf.input_names {
            let _ = write!(out, ",{o}_{i}_re,{o}_{i}_im");
            if frf.has_variance() {
                let _ = write!(out, ",{o}_{i}_var");
            }
            if frf.has_coherence() {
                let _ = write!(out, ",{o}_{i}_coherence");
            }
        }
    }
    out.push('\n');
    for k in 0..frf.len() {
        let _ = write!(out, "{:?}", frf.freqs_hz[k]);
        for o in 0..p {
            for i in 0..m {
                let g = frf.value(k, o, i);
                let _ = write!(out, ",{:?},{:?}", g.re, g.im);
                if let Some(v) = frf.variance(k, o, i) {
                    let _ = write!(out, ",{v:?}");
                }
                if let Some(c) = frf.coherence(k, o, i) {
                    let _ = write!(out, ",{c:?}");
                }
            }
        }
        out.push('\n');
    }
    out
}

/// Reads an FRF file (see the module docs); errors name the file, row and column.
pub fn read_frf(path: &Path) -> Result<Frf, FrequencyError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| FrequencyError::File(format!("{}: cannot read: {e}", path.display())))?;
    read_frf_str(&text, &path.display().to_string())
}

/// The columns of one output/input pair: their indices in the row.
#[derive(Default, Clone)]
struct PairColumns {
    re: Option<usize>,
    im: Option<usize>,
    mag_db: Option<usize>,
    phase_deg: Option<usize>,
    var: Option<usize>,
    coherence: Option<usize>,
}

/// The outputs, the inputs, and for each pair prefix its (output, input) index.
type PairSplit = (Vec<String>, Vec<String>, Vec<(usize, usize)>);

/// Splits the pair prefixes `OUT_IN` into outputs and inputs forming a full product; `None` when no
/// split does.
fn split_pairs(prefixes: &[String]) -> Option<PairSplit> {
    // Every candidate output name and the inputs it pairs with.
    let mut inputs_of: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for prefix in prefixes {
        for (at, _) in prefix.match_indices('_') {
            let (o, i) = (&prefix[..at], &prefix[at + 1..]);
            if !o.is_empty() && !i.is_empty() {
                inputs_of.entry(o).or_default().insert(i);
            }
        }
    }
    // Group the candidate outputs by their input set; a group covering every prefix is the split.
    let mut groups: BTreeMap<Vec<&str>, Vec<&str>> = BTreeMap::new();
    for (o, ins) in &inputs_of {
        groups.entry(ins.iter().copied().collect()).or_default().push(o);
    }
    for (ins, outs) in groups {
        if ins.len() * outs.len() != prefixes.len() {
            continue;
        }
        let mut index = Vec::with_capacity(prefixes.len());
        let ok = prefixes.iter().all(|prefix| {
            let found = outs.iter().enumerate().find_map(|(oi, o)| {
                let rest = prefix.strip_prefix(o)?.strip_prefix('_')?;
                ins.iter().position(|i| *i == rest).map(|ii| (oi, ii))
            });
            found.map(|f| index.push(f)).is_some()
        });
        let distinct: BTreeSet<_> = index.iter().collect();
        if ok && distinct.len() == prefixes.len() {
            // Keep the order of first appearance in the header.
            let mut out_order: Vec<usize> = Vec::new();
            let mut in_order: Vec<usize> = Vec::new();
            for &(o, i) in &index {
                if !out_order.contains(&o) {
                    out_order.push(o);
                }
                if !in_order.contains(&i) {
                    in_order.push(i);
                }
            }
            let outputs = out_order.iter().map(|&o| outs[o].to_string()).collect();
            let inputs = in_order.iter().map(|&i| ins[i].to_string()).collect();
            let renumbered = index
                .iter()
                .map(|(o, i)| {
                    (
                        out_order.iter().position(|x| x == o).expect("listed"),
                        in_order.iter().position(|x| x == i).expect("listed"),
                    )
                })
                .collect();
            return Some((outputs, inputs, renumbered));
        }
    }
    None
}

/// Reads FRF CSV text; `source` names it in errors.
pub fn read_frf_str(text: &str, source: &str) -> Result<Frf, FrequencyError> {
    let err = |msg: String| FrequencyError::File(format!("{source}: {msg}"));
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_row, header) = rows
        .next()
        .ok_or_else(|| err("the file is empty (expected a header row starting with freq_hz)".into()))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let freq_col = names.iter().position(|n| *n == "freq_hz").ok_or_else(|| {
        err(format!("row {header_row}: no column named `freq_hz` (the header is `{header}`)"))
    })?;
    // Column name -> (pair prefix, suffix).
    let mut prefixes: Vec<String> = Vec::new();
    let mut columns: Vec<PairColumns> = Vec::new();
    let mut seen = BTreeSet::new();
    for (c, name) in names.iter().enumerate() {
        if !seen.insert(*name) {
            return Err(err(format!("row {header_row}: the column `{name}` appears twice")));
        }
        if c == freq_col {
            continue;
        }
        let (prefix, suffix) = SUFFIXES
            .iter()
            .find_map(|s| {
                if name == s {
                    Some(("", *s))
                } else {
                    name.strip_suffix(s).and_then(|p| p.strip_suffix('_')).map(|p| (p, *s))
                }
            })
            .ok_or_else(|| {
                err(format!(
                    "row {header_row}, column {}: `{name}` is not OUT_IN_re, _im, _var, _coherence, _mag_db or _phase_deg",
                    c + 1
                ))
            })?;
        let at = match prefixes.iter().position(|p| p == prefix) {
            Some(at) => at,
            None => {
                prefixes.push(prefix.to_string());
                columns.push(PairColumns::default());
                prefixes.len() - 1
            }
        };
        let slot = match suffix {
            "re" => &mut columns[at].re,
            "im" => &mut columns[at].im,
            "mag_db" => &mut columns[at].mag_db,
            "phase_deg" => &mut columns[at].phase_deg,
            "var" => &mut columns[at].var,
            _ => &mut columns[at].coherence,
        };
        *slot = Some(c);
    }
    if prefixes.is_empty() {
        return Err(err(format!("row {header_row}: no response columns (expected OUT_IN_re and OUT_IN_im)")));
    }
    let (outputs, inputs, index) = if prefixes == [""] {
        (vec!["y".to_string()], vec!["u".to_string()], vec![(0, 0)])
    } else if prefixes.iter().any(|p| p.is_empty()) {
        return Err(err(format!(
            "row {header_row}: plain `re`, `im` columns are for a single channel, but the header also names pairs"
        )));
    } else {
        split_pairs(&prefixes).ok_or_else(|| {
            err(format!(
                "row {header_row}: the channels {} are not every output paired with every input",
                prefixes.join(", ")
            ))
        })?
    };
    let (p, m) = (outputs.len(), inputs.len());
    let column_name = |c: usize| names[c];
    for (prefix, cols) in prefixes.iter().zip(&columns) {
        let full = |s: &str| if prefix.is_empty() { s.to_string() } else { format!("{prefix}_{s}") };
        let cartesian = cols.re.is_some() || cols.im.is_some();
        if cartesian && (cols.re.is_none() || cols.im.is_none()) {
            let missing = if cols.re.is_none() { "re" } else { "im" };
            return Err(err(format!(
                "row {header_row}: no column `{}` beside `{}`",
                full(missing),
                full(if missing == "re" { "im" } else { "re" })
            )));
        }
        if !cartesian && (cols.mag_db.is_none() || cols.phase_deg.is_none()) {
            return Err(err(format!(
                "row {header_row}: channel `{prefix}` needs `{}` and `{}`, or `{}` and `{}`",
                full("re"),
                full("im"),
                full("mag_db"),
                full("phase_deg")
            )));
        }
    }
    let with_var = columns.iter().filter(|c| c.var.is_some()).count();
    if with_var != 0 && with_var != columns.len() {
        let (prefix, _) = prefixes.iter().zip(&columns).find(|(_, c)| c.var.is_none()).expect("some lack it");
        return Err(err(format!(
            "row {header_row}: `{prefix}_var` is missing; give a variance for every channel or none"
        )));
    }
    let with_coherence = columns.iter().filter(|c| c.coherence.is_some()).count();
    let with_coherence = with_coherence == columns.len();
    let (mut freqs, mut values, mut variance, mut coherence) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (row, line) in rows {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(err(format!(
                "row {row}: {} fields, expected {} like the header",
                fields.len(),
                names.len()
            )));
        }
        let number = |c: usize| -> Result<f64, FrequencyError> {
            let v: f64 = fields[c].parse().map_err(|_| {
                err(format!("row {row}, column `{}`: `{}` is not a number", column_name(c), fields[c]))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(format!("row {row}, column `{}`: {} is not finite", column_name(c), fields[c])))
            }
        };
        let f = number(freq_col)?;
        if f < 0.0 {
            return Err(err(format!("row {row}, column `freq_hz`: {f} is negative")));
        }
        if let Some(&last) = freqs.last()
            && f <= last
        {
            return Err(err(format!("row {row}, column `freq_hz`: {f} does not increase from {last}")));
        }
        freqs.push(f);
        let mut line_values = vec![c64::new(0.0, 0.0); p * m];
        let mut line_var = vec![0.0; p * m];
        let mut line_coherence = vec![0.0; p * m];
        for (cols, &(o, i)) in columns.iter().zip(&index) {
            let g = match (cols.re, cols.im) {
                (Some(re), Some(im)) => c64::new(number(re)?, number(im)?),
                _ => {
                    let (mag, phase) = (cols.mag_db.expect("checked"), cols.phase_deg.expect("checked"));
                    c64::from_polar(10f64.powf(number(mag)? / 20.0), number(phase)?.to_radians())
                }
            };
            line_values[o * m + i] = g;
            if let Some(c) = cols.var {
                let v = number(c)?;
                if v < 0.0 {
                    return Err(err(format!(
                        "row {row}, column `{}`: a variance of {v} is negative",
                        column_name(c)
                    )));
                }
                line_var[o * m + i] = v;
            }
            if with_coherence {
                let c = cols.coherence.expect("all have it");
                let v = number(c)?;
                if !(0.0..=1.0).contains(&v) {
                    return Err(err(format!(
                        "row {row}, column `{}`: a coherence of {v} is outside [0, 1]",
                        column_name(c)
                    )));
                }
                line_coherence[o * m + i] = v;
            }
        }
        values.extend(line_values);
        variance.extend(line_var);
        coherence.extend(line_coherence);
    }
    if freqs.is_empty() {
        return Err(err(format!("row {header_row}: a header row but no data rows")));
    }
    let mut frf = Frf::new(freqs, outputs, inputs, values).map_err(|e| err(e.to_string()))?;
    if with_var != 0 {
        frf = frf.with_variance(variance).map_err(|e| err(e.to_string()))?;
    }
    if with_coherence {
        frf = frf.with_coherence(coherence).map_err(|e| err(e.to_string()))?;
    }
    Ok(frf)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_by_two() -> Frf {
        let freqs = vec![0.5, 1.0, 2.5];
        let values = (0..12).map(|i| c64::new(i as f64 * 0.1 - 0.3, 1.0 / (i as f64 + 3.0))).collect();
        Frf::new(freqs, vec!["x_um".into(), "lift".into()], vec!["v_in".into(), "u2".into()], values)
            .unwrap()
            .with_variance((0..12).map(|i| i as f64 * 1e-4).collect())
            .unwrap()
    }

    #[test]
    fn what_is_written_reads_back_bit_for_bit() {
        let frf = two_by_two();
        let text = write_frf(&frf);
        assert!(text.starts_with("freq_hz,x_um_v_in_re,x_um_v_in_im,x_um_v_in_var,x_um_u2_re"), "{text}");
        let back = read_frf_str(&text, "t.csv").unwrap();
        assert_eq!(back, frf);
    }

    #[test]
    fn magnitude_and_phase_and_plain_siso_columns() {
        let text = "freq_hz,mag_db,phase_deg\n1,20,90\n2,0,-180\n";
        let frf = read_frf_str(text, "t.csv").unwrap();
        assert_eq!(
            (frf.output_names.clone(), frf.input_names.clone()),
            (vec!["y".to_string()], vec!["u".to_string()])
        );
        assert!((frf.value(0, 0, 0) - c64::new(0.0, 10.0)).norm() < 1e-12);
        assert!((frf.value(1, 0, 0) - c64::new(-1.0, 0.0)).norm() < 1e-12);
        let frf = read_frf_str("freq_hz,re,im\n1,2,3\n", "t.csv").unwrap();
        assert_eq!(frf.value(0, 0, 0), c64::new(2.0, 3.0));
    }

    #[test]
    fn errors_name_the_row_and_column() {
        let cases = [
            ("f,re,im\n1,2,3\n", "no column named `freq_hz`"),
            ("freq_hz,y_u_re,y_u_im\n1,2,x\n", "row 2, column `y_u_im`: `x` is not a number"),
            ("freq_hz,y_u_re,y_u_im\n1,2,3\n1,2,3\n", "row 3, column `freq_hz`: 1 does not increase"),
            ("freq_hz,y_u_re\n1,2\n", "no column `y_u_im`"),
            (
                "freq_hz,y_u_re,y_u_im,y_u_var\n1,2,3,-1\n",
                "row 2, column `y_u_var`: a variance of -1 is negative",
            ),
            ("freq_hz,y_u_re,y_u_im\n1,2\n", "row 2: 2 fields, expected 3"),
            ("freq_hz,y_u_re,y_u_im,y_u_gain\n1,2,3,4\n", "column 4: `y_u_gain` is not"),
            (
                "freq_hz,y1_u1_re,y1_u1_im,y2_u2_re,y2_u2_im\n1,2,3,4,5\n",
                "not every output paired with every input",
            ),
        ];
        for (text, want) in cases {
            let e = read_frf_str(text, "f.csv").unwrap_err().to_string();
            assert!(e.starts_with("f.csv: ") && e.contains(want), "{text:?}: {e}");
        }
    }
}
