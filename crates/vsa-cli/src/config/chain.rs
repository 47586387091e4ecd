//! A virtual chain of cubes as a TOML file (`vsa serve --arm-config FILE`): the links, gravity
//! and friction of [`vsa_sim::qbmove::chain::ChainConfig`]. Every key is optional; the defaults
//! are the ILC experiments' chain (D3.2.2 §4: 0.6 kg cubes, centre of mass 0.05 m, 0.001 kg m²,
//! axes 0.1 m apart, a 0.1 kg bar at the end), vertical.
//!
//! ```toml
//! orientation = "vertical"     # vertical (gravity 9.81 m/s²) | horizontal (none)
//! damping_nm_s_per_rad = 0.01  # viscous friction in every joint
//! coulomb_nm = 0.0             # Coulomb friction in every joint
//! [[links]]                    # one per cube, base first; absent: the ILC chain's
//! mass_kg = 0.6
//! com_m = 0.05
//! inertia_kg_m2 = 0.001
//! length_m = 0.1
//! ```

use serde::{Deserialize, Serialize};
use vsa_core::model::arm::Link;
use vsa_sim::qbmove::chain::{ChainConfig, MAX_CHAIN_CUBES, Orientation};

use super::Invalid;

/// How the chain moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum ArmOrientation {
    /// In a vertical plane, under gravity (9.81 m/s²).
    #[default]
    Vertical,
    /// In a horizontal plane, no gravity.
    Horizontal,
}

impl From<ArmOrientation> for Orientation {
    fn from(o: ArmOrientation) -> Self {
        match o {
            ArmOrientation::Vertical => Orientation::Vertical,
            ArmOrientation::Horizontal => Orientation::Horizontal,
        }
    }
}

/// One link (a `[[links]]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkConfig {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass from the link's axis (m).
    pub com_m: f64,
    /// Inertia about the centre of mass (kg m²).
    pub inertia_kg_m2: f64,
    /// Axis to next axis (m).
    pub length_m: f64,
}

/// The chain file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ChainFile {
    /// Vertical or horizontal.
    pub orientation: ArmOrientation,
    /// Gravity (m/s²); default from the orientation.
    pub gravity_m_per_s2: Option<f64>,
    /// Viscous friction in every joint (N m s/rad); default the single cube's 0.01.
    pub damping_nm_s_per_rad: Option<f64>,
    /// Coulomb friction in every joint (N m); default 0.
    pub coulomb_nm: Option<f64>,
    /// The links, base first; default the ILC chain's for the bus's cubes.
    pub links: Vec<LinkConfig>,
}

impl ChainFile {
    /// The chain for `cubes` cubes: checked, keys named (`links[1].mass_kg`).
    pub fn chain(&self, cubes: usize) -> Result<ChainConfig, Invalid> {
        if !(1..=MAX_CHAIN_CUBES).contains(&cubes) {
            return Err(Invalid::new(
                "ids",
                cubes,
                format!("cubes make a chain of {cubes}: a chain has 1 to {MAX_CHAIN_CUBES} cubes"),
            ));
        }
        let mut c = ChainConfig::qbmove_chain(cubes, self.orientation.into());
        if !self.links.is_empty() {
            if self.links.len() != cubes {
                return Err(Invalid::new(
                    "links",
                    format!("{} tables", self.links.len()),
                    format!(
                        "do not match the bus: give one [[links]] per cube ({cubes}), base first"
                    ),
                ));
            }
            c.links = Vec::with_capacity(cubes);
            for (i, l) in self.links.iter().enumerate() {
                let link = Link::new(l.mass_kg, l.com_m, l.inertia_kg_m2, l.length_m)
                    .map_err(|e| Invalid::from_core(&format!("links[{i}]"), e))?;
                c.links.push(link);
            }
        }
        if let Some(g) = self.gravity_m_per_s2 {
            vsa_core::error::finite("gravity_m_per_s2", g)?;
            c.gravity_m_per_s2 = g;
        }
        if let Some(b) = self.damping_nm_s_per_rad {
            vsa_core::error::non_negative("damping_nm_s_per_rad", b)?;
            c.damping_nm_s_per_rad = b;
        }
        if let Some(f) = self.coulomb_nm {
            vsa_core::error::non_negative("coulomb_nm", f)?;
            c.coulomb_nm = f;
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::from_toml;

    #[test]
    fn the_default_file_is_the_ilc_chain_and_links_are_checked() {
        let f: ChainFile = from_toml("", "t").expect("empty");
        assert_eq!(
            f.chain(3).expect("valid"),
            ChainConfig::qbmove_chain(3, Orientation::Vertical)
        );
        let f: ChainFile = from_toml(
            "orientation = \"horizontal\"\ncoulomb_nm = 0.01\n[[links]]\nmass_kg = 1.0\ncom_m = 0.1\ninertia_kg_m2 = 0.01\nlength_m = 0.2\n",
            "t",
        )
        .expect("parses");
        let c = f.chain(1).expect("valid");
        assert_eq!(
            (c.gravity_m_per_s2, c.coulomb_nm, c.links[0].mass_kg),
            (0.0, 0.01, 1.0)
        );
        assert_eq!(f.chain(2).expect_err("1 link, 2 cubes").key, "links");
        let f: ChainFile = from_toml(
            "[[links]]\nmass_kg = -1.0\ncom_m = 0.1\ninertia_kg_m2 = 0.01\nlength_m = 0.2\n",
            "t",
        )
        .expect("parses");
        assert_eq!(
            f.chain(1).expect_err("negative mass").key,
            "links[0].mass_kg"
        );
        let e = from_toml::<ChainFile>("[[links]]\nmass = 1.0\n", "t").expect_err("unknown key");
        assert!(e.to_string().contains("links[0].mass"), "{e}");
        assert!(f.chain(7).is_err());
    }
}
