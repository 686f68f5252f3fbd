//! Encoders for particle snapshots: VTK XML unstructured grid (`.vtu`) that ParaView opens,
//! one vertex cell per sphere with radius, id, velocity, spin and material as point data.

use crate::particles::Particles;
use std::io::{self, Write};

/// Writes the particles as an ASCII VTU document.
pub fn write_vtu<W: Write>(p: &Particles, time: f64, w: &mut W) -> io::Result<()> {
    let n = p.len();
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        w,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#
    )?;
    writeln!(w, "<UnstructuredGrid>")?;
    writeln!(
        w,
        r#"<FieldData><DataArray type="Float64" Name="TIME" NumberOfTuples="1" format="ascii">{time:e}</DataArray></FieldData>"#
    )?;
    writeln!(w, r#"<Piece NumberOfPoints="{n}" NumberOfCells="{n}">"#)?;
    writeln!(
        w,
        r#"<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">"#
    )?;
    for x in &p.pos {
        writeln!(w, "{:e} {:e} {:e}", x.x, x.y, x.z)?;
    }
    writeln!(w, "</DataArray></Points>")?;
    writeln!(
        w,
        r#"<Cells><DataArray type="Int64" Name="connectivity" format="ascii">"#
    )?;
    for k in 0..n {
        write!(w, "{k} ")?;
    }
    writeln!(w, "\n</DataArray>")?;
    writeln!(
        w,
        r#"<DataArray type="Int64" Name="offsets" format="ascii">"#
    )?;
    for k in 1..=n {
        write!(w, "{k} ")?;
    }
    writeln!(w, "\n</DataArray>")?;
    writeln!(w, r#"<DataArray type="UInt8" Name="types" format="ascii">"#)?;
    for _ in 0..n {
        write!(w, "1 ")?;
    }
    writeln!(w, "\n</DataArray></Cells>")?;
    writeln!(w, r#"<PointData Scalars="radius" Vectors="velocity">"#)?;
    writeln!(
        w,
        r#"<DataArray type="Float64" Name="radius" format="ascii">"#
    )?;
    for r in &p.radius {
        write!(w, "{r:e} ")?;
    }
    writeln!(w, "\n</DataArray>")?;
    writeln!(w, r#"<DataArray type="UInt64" Name="id" format="ascii">"#)?;
    for id in &p.id {
        write!(w, "{id} ")?;
    }
    writeln!(w, "\n</DataArray>")?;
    writeln!(
        w,
        r#"<DataArray type="UInt16" Name="material" format="ascii">"#
    )?;
    for m in &p.material {
        write!(w, "{m} ")?;
    }
    writeln!(w, "\n</DataArray>")?;
    for (name, data) in [("velocity", &p.vel), ("angular_velocity", &p.omega)] {
        writeln!(
            w,
            r#"<DataArray type="Float64" Name="{name}" NumberOfComponents="3" format="ascii">"#
        )?;
        for v in data {
            writeln!(w, "{:e} {:e} {:e}", v.x, v.y, v.z)?;
        }
        writeln!(w, "</DataArray>")?;
    }
    writeln!(w, "</PointData>")?;
    writeln!(w, "</Piece></UnstructuredGrid></VTKFile>")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ParticleInit;
    use nalgebra::Vector3;

    #[test]
    fn vtu_has_one_point_per_particle_and_parses_as_xml_shape() {
        let mut p = Particles::default();
        for k in 0..3 {
            p.push(
                ParticleInit::at_rest(k, Vector3::new(k as f64, 0.0, 0.0), 0.5, 0),
                1000.0,
            );
        }
        let mut buf = Vec::new();
        write_vtu(&p, 0.25, &mut buf).unwrap();
        let s = String::from_utf8(buf).unwrap();
        assert!(s.contains(r#"NumberOfPoints="3""#));
        assert_eq!(
            s.matches("<DataArray").count(),
            s.matches("</DataArray>").count()
        );
        assert!(s.contains("2e0 0e0 0e0"));
        assert!(s.trim_end().ends_with("</VTKFile>"));
    }
}
