#!/usr/bin/env python3
"""Writes the bad-input corpus (small hand-made files). Text files are spelled out here so
the expected line numbers in ../bad_inputs.rs can be checked by eye; binary ones are packed."""
import struct, os
os.chdir(os.path.dirname(os.path.abspath(__file__)))
T = {}
T["obj_empty.obj"] = ""
T["obj_only_comments.obj"] = "# a comment\n\n# another\n"
T["obj_no_faces.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
T["obj_index_out_of_range.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n"
T["obj_index_zero.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"
T["obj_negative_too_far.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -9\n"
T["obj_nan.obj"] = "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"
T["obj_inf.obj"] = "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n"
T["obj_bad_coord.obj"] = "v 0 0 0\nv 1 abc 0\nv 0 1 0\nf 1 2 3\n"
T["obj_two_coords.obj"] = "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n"
T["obj_bad_face_token.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n"
T["obj_repeated_index.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 1 4\n"
T["obj_duplicate_face.obj"] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 2 3 1\nf 3 2 1\n"
T["obj_unreferenced.obj"] = "v 5 5 5\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 6 6 6\nf 2 3 4\n"
T["obj_groups_weld.obj"] = ("o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
                            "o b\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf -3 -1 -2\n")
T["off_empty.off"] = "\n\n"
T["off_bad_header.off"] = "OFX\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
T["off_4d.off"] = "4OFF\n3 1 0\n0 0 0 0\n1 0 0 0\n0 1 0 0\n3 0 1 2\n"
T["off_bad_counts.off"] = "OFF\n3 one 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
T["off_missing_vertices.off"] = "OFF\n# header says 5 vertices\n5 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
T["off_missing_faces.off"] = "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
T["off_extra_faces.off"] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 2 1 0\n"
T["off_index_out_of_range.off"] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"
T["off_negative_index.off"] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"
T["off_nan.off"] = "OFF\n3 1 0\n0 0 0\n1 NaN 0\n0 1 0\n3 0 1 2\n"
T["off_short_face.off"] = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n"
T["off_zero_area.off"] = "OFF\n4 2 0\n0 0 0\n1 0 0\n2 0 0\n0 1 0\n3 0 1 3\n3 0 1 2\n"
T["off_two_vertex_face.off"] = "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n2 0 1\n"
T["off_modelnet_quirk_quad.off"] = "OFF4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
T["ply_empty.ply"] = ""
T["ply_no_end_header.ply"] = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
T["ply_bad_format.ply"] = "ply\nformat binary_middle_endian 1.0\nend_header\n"
T["ply_no_face_element.ply"] = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                "property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
HDR = ("ply\nformat ascii 1.0\nelement vertex {v}\nproperty float x\nproperty float y\n"
       "property float z\nelement face {f}\nproperty list uchar int vertex_indices\nend_header\n")
T["ply_ascii_index_out_of_range.ply"] = HDR.format(v=3, f=1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"
T["ply_ascii_nan.ply"] = HDR.format(v=3, f=1) + "0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n"
T["ply_ascii_missing_face.ply"] = HDR.format(v=3, f=2) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
T["ply_ascii_missing_z.ply"] = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
    "property float y\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    "0 0\n1 0\n0 1\n3 0 1 2\n")
T["stl_empty.stl"] = ""
T["stl_ascii_nan.stl"] = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                          "vertex 0 nan 0\nendloop\nendfacet\nendsolid t\n")
T["stl_ascii_unterminated.stl"] = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
T["stl_ascii_bad_keyword.stl"] = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertx 1 0 0\n"
                                  "vertex 0 1 0\nendloop\nendfacet\nendsolid t\n")
FACET = "facet normal 0 0 1\nouter loop\nvertex {}\nvertex {}\nvertex {}\nendloop\nendfacet\n"
T["stl_ascii_weld.stl"] = ("solid t\n" + FACET.format("0 0 0", "1 0 0", "0 1 0")
                           + FACET.format("1 0 0", "1 1 0", "0 1 0") + "endsolid t\n")
T["stl_ascii_only_degenerate.stl"] = ("solid t\n" + FACET.format("0 0 0", "1 0 0", "2 0 0")
                                      + "endsolid t\n")
T["unknown_format.dat"] = "hello, this is not a mesh\n"
# Point clouds (.xyz): `load` wants triangles, so a good cloud is "no faces" there;
# `load_shape` reads it (crates/mesh/tests/clouds.rs).
T["xyz_short_line.xyz"] = "0 0 0\n1 2\n"
T["xyz_nan.xyz"] = "# x y z\n0 0 0\n1 nan 0\n"
T["xyz_cloud.xyz"] = "0 0 0\n1 0 0\n0 1 0\n"
for name, text in T.items():
    with open(name, "w") as f:
        f.write(text)

def binply(endian, fmt_v, list_c, list_i, verts, faces, cut=0):
    tag = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    names = {"f": "float", "d": "double", "B": "uchar", "H": "ushort", "I": "uint", "i": "int", "h": "short", "b": "char"}
    h = (f"ply\nformat {tag} 1.0\ncomment hand-made\nelement vertex {len(verts)}\n"
         f"property {names[fmt_v]} x\nproperty {names[fmt_v]} y\nproperty {names[fmt_v]} z\n"
         f"property uchar red\n"
         f"element face {len(faces)}\nproperty list {names[list_c]} {names[list_i]} vertex_indices\nend_header\n")
    b = h.encode()
    for v in verts:
        b += struct.pack(endian + 3 * fmt_v + "B", *v, 200)
    for f in faces:
        b += struct.pack(endian + list_c + len(f) * list_i, len(f), *f)
    return b[: len(b) - cut]

V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
B = {}
B["ply_binary_le_truncated.ply"] = binply("<", "f", "B", "i", V, [(0, 1, 2), (0, 1, 3)], cut=3)
B["ply_binary_le_duplicate.ply"] = binply("<", "d", "B", "I", V, [(0, 1, 2), (1, 2, 0), (0, 1, 3)])
B["ply_binary_be_repeated.ply"] = binply(">", "f", "H", "h", V, [(0, 1, 2), (3, 3, 1)])
B["ply_binary_be_out_of_range.ply"] = binply(">", "d", "b", "I", V, [(0, 1, 9)])
B["ply_binary_le_quad.ply"] = binply("<", "f", "I", "I", V, [(0, 1, 3, 2)])

def binstl(tris, count=None, cut=0):
    b = b"solid but actually binary".ljust(80, b" ")
    b += struct.pack("<I", len(tris) if count is None else count)
    for t in tris:
        b += struct.pack("<3f", 0, 0, 1)
        for p in t:
            b += struct.pack("<3f", *p)
        b += b"\0\0"
    return b[: len(b) - cut]

TRI = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
B["stl_binary_truncated.stl"] = binstl([TRI, TRI], cut=20)
B["stl_binary_short_header.stl"] = b"\x01\x02" * 25
B["stl_binary_zero_area.stl"] = binstl([TRI, [(0, 0, 0), (1, 0, 0), (3, 0, 0)]])
B["stl_binary_inf.stl"] = binstl([[(0, 0, 0), (1, 0, 0), (0, float("inf"), 0)]])
B["stl_binary_weld_tetra.stl"] = binstl([[V[0], V[2], V[1]], [V[0], V[1], V[3]], [V[1], V[2], V[3]], [V[0], V[3], V[2]]])
for name, data in B.items():
    with open(name, "wb") as f:
        f.write(data)
print(len(T) + len(B), "files")
