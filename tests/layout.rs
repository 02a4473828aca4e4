//! Host ↔ shader layout: every shared struct's member offsets and array stride, as glslang
//! emits them into SPIR-V, equal the Rust `offset_of!`/`size_of`.
use neelab::gpu_types::{all_structs, glsl_header};
use neelab::shaders::{compile_glsl, Stage};
use std::collections::HashMap;

const OP_NAME: u32 = 5;
const OP_MEMBER_NAME: u32 = 6;
const OP_TYPE_RUNTIME_ARRAY: u32 = 29;
const OP_DECORATE: u32 = 71;
const OP_MEMBER_DECORATE: u32 = 72;
const DECORATION_ARRAY_STRIDE: u32 = 6;
const DECORATION_OFFSET: u32 = 35;

fn string_at(words: &[u32]) -> String {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).take_while(|&b| b != 0).collect();
    String::from_utf8(bytes).unwrap()
}

#[derive(Default)]
struct Spirv {
    names: HashMap<u32, String>,
    member_names: HashMap<(u32, u32), String>,
    member_offsets: HashMap<(u32, u32), u32>,
    array_strides: HashMap<u32, u32>,
    runtime_array_element: HashMap<u32, u32>,
}

fn parse(code: &[u32]) -> Spirv {
    let mut s = Spirv::default();
    let mut i = 5;
    while i < code.len() {
        let (count, op) = ((code[i] >> 16) as usize, code[i] & 0xFFFF);
        let w = &code[i..i + count];
        match op {
            OP_NAME => {
                s.names.insert(w[1], string_at(&w[2..]));
            }
            OP_MEMBER_NAME => {
                s.member_names.insert((w[1], w[2]), string_at(&w[3..]));
            }
            OP_MEMBER_DECORATE if w[3] == DECORATION_OFFSET => {
                s.member_offsets.insert((w[1], w[2]), w[4]);
            }
            OP_DECORATE if w[2] == DECORATION_ARRAY_STRIDE => {
                s.array_strides.insert(w[1], w[3]);
            }
            OP_TYPE_RUNTIME_ARRAY => {
                s.runtime_array_element.insert(w[1], w[2]);
            }
            _ => {}
        }
        i += count.max(1);
    }
    s
}

#[test]
fn shared_structs_match_spirv_offsets_and_strides() {
    let structs = all_structs();
    let mut src = String::from("#version 460\n#extension GL_EXT_scalar_block_layout : require\n");
    src.push_str("#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require\n");
    src.push_str(&glsl_header());
    src.push_str("layout(local_size_x = 1) in;\n");
    for (i, (name, _, _)) in structs.iter().enumerate() {
        src.push_str(&format!("layout(set = 0, binding = {i}, scalar) buffer Block{i} {{ {name} items{i}[]; }};\n"));
    }
    // Touch every member so none can be dropped.
    src.push_str("void main() {\n");
    for (i, (_, fields, _)) in structs.iter().enumerate() {
        for f in fields {
            src.push_str(&format!("    items{i}[1].{n} = items{i}[0].{n};\n", n = f.name));
        }
    }
    src.push_str("}\n");
    let spirv = compile_glsl("layout_test.comp", &src, Stage::Compute, &[]).unwrap();
    let s = parse(&spirv);

    for (name, fields, size) in &structs {
        let ids: Vec<u32> = s.names.iter().filter(|(_, n)| n == name).map(|(id, _)| *id).collect();
        let id = ids
            .iter()
            .copied()
            .find(|id| s.member_offsets.contains_key(&(*id, 0)))
            .unwrap_or_else(|| panic!("{name}: no laid-out struct in SPIR-V"));
        for (m, f) in fields.iter().enumerate() {
            let m = m as u32;
            assert_eq!(s.member_names.get(&(id, m)).map(String::as_str), Some(f.name), "{name} member {m}");
            assert_eq!(
                s.member_offsets.get(&(id, m)).copied(),
                Some(f.offset as u32),
                "{name}.{}: GLSL vs Rust offset",
                f.name
            );
        }
        let array = s.runtime_array_element.iter().find(|(_, el)| **el == id).map(|(a, _)| *a).expect("runtime array");
        assert_eq!(s.array_strides.get(&array).copied(), Some(*size as u32), "{name}: array stride vs size_of");
    }
}
