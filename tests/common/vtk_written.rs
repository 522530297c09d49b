//! Files written by VTK 9.7 itself, shared by the I/O test crates (real foreign input that
//! nobody on this project wrote by hand).
#![allow(dead_code)]

/// The unit tetrahedron written by VTK 9.7's `vtkXMLPolyDataWriter` (appended data, base64,
/// uncompressed, UInt32 headers; header and data encoded as one stream, header-only blocks for
/// the empty Verts/Lines/Strips arrays).
pub const VTK_WRITTEN_APPENDED_B64_VTP: &str = r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian" header_type="UInt32">
  <PolyData>
    <Piece NumberOfPoints="4"                    NumberOfVerts="0"                    NumberOfLines="0"                    NumberOfStrips="0"                    NumberOfPolys="4"                   >
      <PointData>
      </PointData>
      <CellData Scalars="label_a">
        <DataArray type="Int32" Name="label_a" format="appended" RangeMin="0"                    RangeMax="0"                    offset="0"                   />
        <DataArray type="Int32" Name="label_b" format="appended" RangeMin="1"                    RangeMax="1"                    offset="28"                  />
      </CellData>
      <Points>
        <DataArray type="Float64" Name="Points" NumberOfComponents="3" format="appended" RangeMin="0"                    RangeMax="1"                    offset="56"                  />
      </Points>
      <Verts>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="192"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="200"                 />
      </Verts>
      <Lines>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="208"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="216"                 />
      </Lines>
      <Strips>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="224"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="232"                 />
      </Strips>
      <Polys>
        <DataArray type="Int64" Name="connectivity" format="appended" RangeMin=""                     RangeMax=""                     offset="240"                 />
        <DataArray type="Int64" Name="offsets" format="appended" RangeMin=""                     RangeMax=""                     offset="376"                 />
      </Polys>
    </Piece>
  </PolyData>
  <AppendedData encoding="base64">
   _EAAAAAAAAAAAAAAAAAAAAAAAAAA=EAAAAAEAAAABAAAAAQAAAAEAAAA=YAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAPA/AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA8D8AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAADwPw==AAAAAA==AAAAAA==AAAAAA==AAAAAA==AAAAAA==AAAAAA==YAAAAAAAAAAAAAAAAQAAAAAAAAACAAAAAAAAAAAAAAAAAAAAAwAAAAAAAAABAAAAAAAAAAAAAAAAAAAAAgAAAAAAAAADAAAAAAAAAAEAAAAAAAAAAwAAAAAAAAACAAAAAAAAAA==IAAAAAMAAAAAAAAABgAAAAAAAAAJAAAAAAAAAAwAAAAAAAAA
  </AppendedData>
</VTKFile>
"#;

/// The unit tetrahedron written by VTK 9.7's `vtkPolyDataWriter` (legacy 5.1, ASCII, with
/// METADATA blocks and labels split between SCALARS and FIELD).
pub const VTK_WRITTEN_51_ASCII_VTK: &str = r#"# vtk DataFile Version 5.1
vtk output
ASCII
DATASET POLYDATA
POINTS 4 double
0 0 0 1 0 0 0 1 0 
0 0 1 
METADATA
INFORMATION 1
NAME L2_NORM_RANGE LOCATION vtkDataArray
DATA 2 0 1 

POLYGONS 5 12
OFFSETS vtktypeint64
0 3 6 9 12 
CONNECTIVITY vtktypeint64
0 1 2 0 3 1 0 2 3 
1 3 2 
CELL_DATA 4
SCALARS label_a int 
LOOKUP_TABLE default
0 0 0 0 
METADATA
INFORMATION 0

FIELD FieldData 1
label_b 1 4 int
1 1 1 1 
METADATA
INFORMATION 0

"#;
