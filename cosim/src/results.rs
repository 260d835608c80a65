//! What a run records: one value per sample k = 0…N for each recorded variable.

use std::fmt::Write as _;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Results {
    /// `time`, then `component.variable` for every recorded variable.
    pub names: Vec<String>,
    pub cols: Vec<Vec<f64>>,
    /// Per column: the FMU unit and display unit of the variable (time: "s").
    pub units: Vec<(Option<String>, Option<String>)>,
    /// Warnings the FMUs reported (fmi2Warning), with the time and the component.
    pub warnings: Vec<String>,
    /// The model name and GUID of each component's FMU: what exactly ran.
    pub components: Vec<ComponentInfo>,
    pub base_step: f64,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComponentInfo {
    pub name: String,
    pub model: String,
    pub guid: String,
    pub source: String,
    pub step: f64,
}

impl Results {
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.cols[i].as_slice())
    }

    /// The column `name`, or an error that lists what was recorded.
    pub fn need(&self, name: &str) -> Result<&[f64], String> {
        self.col(name).ok_or_else(|| {
            format!(
                "\"{name}\" was not recorded (recorded: {})",
                self.names.join(", ")
            )
        })
    }

    pub fn time(&self) -> &[f64] {
        &self.cols[0]
    }

    pub fn len(&self) -> usize {
        self.cols.first().map_or(0, Vec::len)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// CSV with round-trip precision (`{:?}`), so another master's run can be compared bit
    /// for bit.
    pub fn to_csv(&self) -> String {
        let mut s = self.names.join(",");
        s.push('\n');
        for k in 0..self.len() {
            for (i, c) in self.cols.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                let _ = write!(s, "{:?}", c[k]);
            }
            s.push('\n');
        }
        s
    }
}
