//! An ONNX graph under construction: nodes in order, initializers, and fresh names, over the
//! protobuf messages of `onnx-ir` (Burn's ONNX importer).

use half::f16;
use onnx_ir::{AttributeProto, AttributeType, GraphProto, NodeProto, TensorProto, ValueInfoProto};
use std::collections::HashMap;

/// ONNX element types (`TensorProto.DataType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Elem {
    F32 = 1,
    U8 = 2,
    I8 = 3,
    I64 = 7,
    F16 = 10,
}

/// A dimension of a graph input or output.
pub enum Dim {
    Fixed(usize),
    /// Given at run time (`height`, `width`).
    Named(&'static str),
}

/// A node attribute.
pub enum Attr {
    Int(i64),
    Ints(Vec<i64>),
    Float(f32),
    Str(&'static str),
}

#[derive(Default)]
pub struct Graph {
    pub proto: GraphProto,
    names: usize,
    /// Constants already written, by element type, dims and values (f32 as bits): each value
    /// is written once.
    constants: HashMap<(i32, Vec<i64>, Vec<i64>), String>,
}

impl Graph {
    /// A fresh value name `hint_N`.
    pub fn fresh(&mut self, hint: &str) -> String {
        self.names += 1;
        format!("{hint}_{}", self.names)
    }

    /// Node `op` over `inputs` with one output; its name.
    pub fn node(&mut self, op: &str, inputs: &[&str], attrs: Vec<(&str, Attr)>) -> String {
        let out = self.fresh(&op.to_ascii_lowercase());
        self.node_to(op, inputs, &out, attrs);
        out
    }

    /// Node `op` writing `out`.
    pub fn node_to(&mut self, op: &str, inputs: &[&str], out: &str, attrs: Vec<(&str, Attr)>) {
        let mut n = NodeProto::new();
        n.op_type = op.into();
        n.name = format!("n{}_{out}", self.proto.node.len());
        n.input = inputs.iter().map(|s| s.to_string()).collect();
        n.output = vec![out.to_string()];
        n.attribute = attrs.into_iter().map(|(k, v)| attribute(k, v)).collect();
        self.proto.node.push(n);
    }

    /// An initializer `name` of `dims` from f32 values, stored as `elem` (F32 or F16).
    pub fn weight(&mut self, name: &str, dims: &[usize], values: &[f32], elem: Elem) -> String {
        let mut t = TensorProto::new();
        t.name = name.into();
        t.dims = dims.iter().map(|&d| d as i64).collect();
        t.data_type = elem as i32;
        let raw: Vec<u8> = match elem {
            Elem::F16 => values
                .iter()
                .flat_map(|&v| f16::from_f32(v).to_le_bytes())
                .collect(),
            _ => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        };
        t.raw_data = raw.into();
        self.proto.initializer.push(t);
        name.to_string()
    }

    /// An int8 initializer `name` of `dims`.
    pub fn int8_weight(&mut self, name: &str, dims: &[usize], values: &[i8]) -> String {
        let mut t = TensorProto::new();
        t.name = name.into();
        t.dims = dims.iter().map(|&d| d as i64).collect();
        t.data_type = Elem::I8 as i32;
        t.raw_data = values.iter().map(|&v| v as u8).collect::<Vec<u8>>().into();
        self.proto.initializer.push(t);
        name.to_string()
    }

    /// An int8 constant of `dims` (zero points; written once per value).
    pub fn int8s(&mut self, dims: &[usize], values: &[i8]) -> String {
        let key = (
            Elem::I8 as i32,
            dims.iter().map(|&d| d as i64).collect(),
            values.iter().map(|&v| i64::from(v)).collect(),
        );
        if let Some(n) = self.constants.get(&key) {
            return n.clone();
        }
        let name = self.fresh("int8");
        self.int8_weight(&name, dims, values);
        self.constants.insert(key, name.clone());
        name
    }

    /// An f32 constant of `dims` (written once per value).
    pub fn floats(&mut self, dims: &[usize], values: &[f32]) -> String {
        let key = (
            Elem::F32 as i32,
            dims.iter().map(|&d| d as i64).collect(),
            values.iter().map(|v| i64::from(v.to_bits())).collect(),
        );
        if let Some(n) = self.constants.get(&key) {
            return n.clone();
        }
        let name = self.fresh("const");
        self.weight(&name, dims, values, Elem::F32);
        self.constants.insert(key, name.clone());
        name
    }

    /// An f32 scalar.
    pub fn scalar(&mut self, v: f32) -> String {
        self.floats(&[], &[v])
    }

    /// An int64 vector constant (shapes, axes, pads, slice bounds).
    pub fn ints(&mut self, values: &[i64]) -> String {
        let key = (Elem::I64 as i32, vec![values.len() as i64], values.to_vec());
        if let Some(n) = self.constants.get(&key) {
            return n.clone();
        }
        let name = self.fresh("ints");
        let mut t = TensorProto::new();
        t.name = name.clone();
        t.dims = vec![values.len() as i64];
        t.data_type = Elem::I64 as i32;
        t.int64_data = values.to_vec();
        self.proto.initializer.push(t);
        self.constants.insert(key, name.clone());
        name
    }

    /// `x` reshaped to `dims`.
    pub fn reshape(&mut self, x: &str, dims: &[i64]) -> String {
        let shape = self.ints(dims);
        self.node("Reshape", &[x, &shape], vec![])
    }

    /// `x`[starts..ends] along `axes`.
    pub fn slice(&mut self, x: &str, starts: &[i64], ends: &[i64], axes: &[i64]) -> String {
        let (s, e) = (self.ints(starts), self.ints(ends));
        self.slice_by(x, (&s, &e), axes)
    }

    /// `x`[starts..ends] along `axes`, the bounds int64 values of the graph.
    pub fn slice_by(&mut self, x: &str, (starts, ends): (&str, &str), axes: &[i64]) -> String {
        let a = self.ints(axes);
        self.node("Slice", &[x, starts, ends, &a], vec![])
    }

    /// `x` without its size-1 axes `axes`.
    pub fn squeeze(&mut self, x: &str, axes: &[i64]) -> String {
        let a = self.ints(axes);
        self.node("Squeeze", &[x, &a], vec![])
    }

    /// `x` with size-1 axes inserted at `axes`.
    pub fn unsqueeze(&mut self, x: &str, axes: &[i64]) -> String {
        let a = self.ints(axes);
        self.node("Unsqueeze", &[x, &a], vec![])
    }

    /// The int64 vector `lead` followed by the int64 vector value `rest` (a shape).
    pub fn shape_of(&mut self, lead: &[i64], rest: &str) -> String {
        let lead = self.ints(lead);
        self.node("Concat", &[&lead, rest], vec![("axis", Attr::Int(0))])
    }

    /// Zeros of the shape held by the int64 vector value `shape`.
    pub fn zeros(&mut self, shape: &str) -> String {
        let zero = self.scalar(0.0);
        self.node("Expand", &[&zero, shape], vec![])
    }

    pub fn transpose(&mut self, x: &str, perm: &[i64]) -> String {
        self.node("Transpose", &[x], vec![("perm", Attr::Ints(perm.to_vec()))])
    }

    pub fn binary(&mut self, op: &str, x: &str, y: &str) -> String {
        self.node(op, &[x, y], vec![])
    }

    /// A graph input or output `name` of `elem` and `dims`.
    pub fn value_info(name: &str, elem: Elem, dims: &[Dim]) -> ValueInfoProto {
        let mut v = ValueInfoProto::new();
        v.name = name.into();
        let t = v.type_.mut_or_insert_default().mut_tensor_type();
        t.elem_type = elem as i32;
        let shape = t.shape.mut_or_insert_default();
        for d in dims {
            shape.dim.push(Default::default());
            if let Some(dim) = shape.dim.last_mut() {
                match d {
                    Dim::Fixed(n) => dim.set_dim_value(*n as i64),
                    Dim::Named(s) => dim.set_dim_param(s.to_string()),
                }
            }
        }
        v
    }
}

fn attribute(name: &str, v: Attr) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    let kind = match v {
        Attr::Int(i) => {
            a.i = i;
            AttributeType::INT
        }
        Attr::Ints(v) => {
            a.ints = v;
            AttributeType::INTS
        }
        Attr::Float(f) => {
            a.f = f;
            AttributeType::FLOAT
        }
        Attr::Str(s) => {
            a.s = s.as_bytes().to_vec().into();
            AttributeType::STRING
        }
    };
    a.type_ = kind.into();
    a
}
