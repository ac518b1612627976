//! Native code for the compiler's tapes, through Cranelift.
//!
//! A [`NativeTape`] computes exactly what [`Tape::eval`] computes (the same
//! operations in the same order, so the same bits) without the interpreter's
//! dispatch: every register becomes an SSA value the register allocator keeps in
//! machine registers where it can. Parameters stay inputs read from their slots,
//! so a compiled model still runs with new parameter values unchanged.
//!
//! Long tapes are cut into functions of [`CHUNK`] operations, so code generation
//! stays linear in the tape length; a value one chunk hands to a later one goes
//! through a spill slot. Elementary functions but `sqrt` and `abs` (`min` and
//! `max` included), `pow` and table lookups are calls into the same Rust functions
//! the interpreter uses.
//!
//! This crate and the solver's IDA wrapper are the only places with `unsafe`:
//! here, to call the generated code and to read the inputs through raw pointers.
#![allow(unsafe_code)]

use std::mem::offset_of;
use std::sync::Arc;

use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{
    types, AbiParam, InstBuilder, MemFlagsData, Signature, StackSlotData, StackSlotKind, UserFuncName, Value,
};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{default_libcall_names, FuncId, Linkage, Module};
use ehac_compiler::expr::{eval_f1, eval_f2, CmpOp, Func1, Func2};
use ehac_compiler::table::Table;
use ehac_compiler::tape::{Inputs, Op, Tape};

/// Operations per generated function.
pub const CHUNK: usize = 4096;

/// Jacobians with more nonzeros than this assemble them in a loop: as straight-line
/// code the assembly alone would outgrow the instruction cache, and every call
/// would stream it from memory (an RC ladder of 100 000 stages ran its Jacobian at
/// half the interpreter's rate that way).
pub const ASSEMBLY_LIMIT: usize = CHUNK;

/// What the generated code reads, laid out for it: the pointers of [`Inputs`].
#[repr(C)]
struct Frame {
    t: f64,
    y: *const f64,
    yp: *const f64,
    p: *const f64,
    relations: *const bool,
    d: *const f64,
    pre: *const f64,
    tables: *const Table,
    /// For Jacobians: IDA's `cj`, and where the assembled nonzeros go.
    cj: f64,
    values: *mut f64,
}

type ChunkFn = unsafe extern "C" fn(frame: *const Frame, spill: *mut f64, out: *mut f64);

extern "C" fn call_f1(code: u32, x: f64) -> f64 {
    eval_f1(Func1::ALL[code as usize], x)
}

extern "C" fn call_f2(code: u32, x: f64, y: f64) -> f64 {
    eval_f2(Func2::ALL[code as usize], x, y)
}

extern "C" fn call_pow(x: f64, y: f64) -> f64 {
    x.powf(y)
}

extern "C" fn call_powi(x: f64, n: i32) -> f64 {
    x.powi(n)
}

/// # Safety
/// `tables` points to the [`NativeTape::tables`] of the running tape and `index` is
/// one of its tables (the code generator only emits indices the tape had).
unsafe extern "C" fn call_table(tables: *const Table, index: u32, a: f64, b: f64, deriv: u32) -> f64 {
    (*tables.add(index as usize)).eval(a, b, deriv as u8)
}

/// # Safety
/// As [`call_table`], and `out` points to two writable `f64`s.
unsafe extern "C" fn call_table_partials(tables: *const Table, index: u32, a: f64, b: f64, out: *mut f64) {
    let (da, db) = (*tables.add(index as usize)).partials(a, b);
    *out = da;
    *out.add(1) = db;
}

/// The JIT memory, kept alive while any tape compiled into it exists.
struct Code(Option<JITModule>);

// SAFETY: after `finalize_definitions` the module is never touched again except to
// free its memory when the last tape goes; the code it holds is immutable.
unsafe impl Send for Code {}
unsafe impl Sync for Code {}

impl Drop for Code {
    fn drop(&mut self) {
        if let Some(module) = self.0.take() {
            // SAFETY: the last `NativeTape` holding this code is being dropped, so no
            // function pointer into it can be called any more.
            unsafe { module.free_memory() };
        }
    }
}

/// A tape in native code; evaluate with [`NativeTape::eval`].
pub struct NativeTape {
    chunks: Vec<ChunkFn>,
    /// Assembly of Jacobian nonzeros from the outputs (empty for other tapes).
    assembly: Vec<ChunkFn>,
    nonzeros: usize,
    /// The nonzeros of a Jacobian above [`ASSEMBLY_LIMIT`], assembled in a loop.
    looped: Vec<(Option<u32>, Option<u32>)>,
    tables: Vec<Table>,
    spill: usize,
    outputs: usize,
    /// One more than the largest index read of y, y', p, relations, d and pre.
    reads: [usize; 6],
    _code: Arc<Code>,
}

/// A tape to compile and, for a Jacobian, how its nonzeros come out of the
/// outputs: `dF/dy + cj dF/dy'` from a pair of outputs (`None`: zero), computed as
/// the interpreter's caller computes it.
#[derive(Clone, Copy)]
pub struct Source<'a> {
    pub tape: &'a Tape,
    pub nonzeros: &'a [(Option<u32>, Option<u32>)],
}

impl<'a> From<&'a Tape> for Source<'a> {
    fn from(tape: &'a Tape) -> Self {
        Source { tape, nonzeros: &[] }
    }
}

impl std::fmt::Debug for NativeTape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NativeTape")
            .field("chunks", &self.chunks.len())
            .field("outputs", &self.outputs)
            .finish()
    }
}

impl NativeTape {
    /// Generates native code for `tape`; `Err` if this host has no Cranelift backend.
    pub fn compile(tape: &Tape) -> Result<NativeTape, String> {
        Self::compile_all(&[tape.into()]).map(|mut v| v.remove(0))
    }

    /// Generates native code for several tapes into one block of executable memory.
    pub fn compile_all(sources: &[Source]) -> Result<Vec<NativeTape>, String> {
        let mut flags = settings::builder();
        let set = |flags: &mut settings::Builder, k: &str, v: &str| flags.set(k, v).map_err(|e| e.to_string());
        set(&mut flags, "use_colocated_libcalls", "false")?;
        set(&mut flags, "is_pic", "false")?;
        set(&mut flags, "opt_level", "speed")?;
        // The generator emits only well-formed code (the agreement tests check it).
        set(&mut flags, "enable_verifier", "false")?;
        let isa = cranelift_native::builder()
            .map_err(|e| e.to_string())?
            .finish(settings::Flags::new(flags))
            .map_err(|e| e.to_string())?;
        let mut builder = JITBuilder::with_isa(isa, default_libcall_names());
        builder.symbol("ehac_f1", call_f1 as *const u8);
        builder.symbol("ehac_f2", call_f2 as *const u8);
        builder.symbol("ehac_pow", call_pow as *const u8);
        builder.symbol("ehac_powi", call_powi as *const u8);
        builder.symbol("ehac_table", call_table as *const u8);
        builder.symbol("ehac_table_partials", call_table_partials as *const u8);
        let mut module = JITModule::new(builder);
        let mut gen = Generator::new(&mut module)?;
        let ids: Vec<(Vec<FuncId>, Vec<FuncId>)> = sources
            .iter()
            .map(|source| {
                let assembled = if source.nonzeros.len() <= ASSEMBLY_LIMIT {
                    gen.assembly(source.nonzeros)?
                } else {
                    Vec::new()
                };
                Ok((gen.tape(source.tape)?, assembled))
            })
            .collect::<Result<_, String>>()?;
        drop(gen);
        module.finalize_definitions().map_err(|e| e.to_string())?;
        let resolve = |ids: &[FuncId]| -> Vec<ChunkFn> {
            ids.iter()
                .map(|&id| {
                    let ptr = module.get_finalized_function(id);
                    // SAFETY: the function was generated with `ChunkFn`'s signature.
                    unsafe { std::mem::transmute::<*const u8, ChunkFn>(ptr) }
                })
                .collect()
        };
        let functions: Vec<(Vec<ChunkFn>, Vec<ChunkFn>)> = ids
            .iter()
            .map(|(tape, assembly)| (resolve(tape), resolve(assembly)))
            .collect();
        let code = Arc::new(Code(Some(module)));
        Ok(sources
            .iter()
            .zip(functions)
            .map(|(source, (chunks, assembly))| NativeTape {
                chunks,
                assembly,
                nonzeros: source.nonzeros.len(),
                looped: if source.nonzeros.len() > ASSEMBLY_LIMIT {
                    source.nonzeros.to_vec()
                } else {
                    Vec::new()
                },
                tables: source.tape.tables.clone(),
                spill: if source.tape.ops.len() > CHUNK {
                    source.tape.ops.len()
                } else {
                    0
                },
                outputs: source.tape.outputs.len(),
                reads: reads(source.tape),
                _code: code.clone(),
            })
            .collect())
    }

    /// Scratch space for [`NativeTape::eval`]: the spill slots of long tapes.
    pub fn scratch(&self) -> Vec<f64> {
        vec![0.0; self.spill]
    }

    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Evaluates the tape's outputs into `out`, as [`Tape::eval`] does.
    ///
    /// Panics if an input slice is shorter than the tape reads, or `spill` or `out`
    /// shorter than [`NativeTape::scratch`] and [`NativeTape::outputs`]: the
    /// generated code does not check bounds, so this does it once per call.
    pub fn eval(&self, inp: &Inputs, spill: &mut [f64], out: &mut [f64]) {
        let frame = self.frame(inp, spill, out, 0.0, std::ptr::null_mut());
        self.run(&self.chunks, &frame, spill, out);
    }

    /// Evaluates a Jacobian tape and assembles its nonzeros into `values`
    /// (`dF/dy + cj dF/dy'`, see [`Source::nonzeros`]); `out` receives the outputs
    /// on the way. Panics as [`NativeTape::eval`] does, or if `values` is short.
    pub fn eval_jacobian(&self, inp: &Inputs, cj: f64, spill: &mut [f64], out: &mut [f64], values: &mut [f64]) {
        assert!(values.len() >= self.nonzeros);
        let frame = self.frame(inp, spill, out, cj, values.as_mut_ptr());
        self.run(&self.chunks, &frame, spill, out);
        self.run(&self.assembly, &frame, spill, out);
        let get = |k: Option<u32>| k.map_or(0.0, |k| out[k as usize]);
        for (v, &(dy, dyp)) in values.iter_mut().zip(&self.looped) {
            *v = get(dy) + cj * get(dyp);
        }
    }

    fn frame(&self, inp: &Inputs, spill: &[f64], out: &[f64], cj: f64, values: *mut f64) -> Frame {
        let lengths = [
            inp.y.len(),
            inp.yp.len(),
            inp.p.len(),
            inp.relations.len(),
            inp.d.len(),
            inp.pre.len(),
        ];
        assert!(
            spill.len() >= self.spill
                && out.len() >= self.outputs
                && lengths.iter().zip(&self.reads).all(|(have, need)| have >= need),
            "native tape: input or scratch slices shorter than the tape reads"
        );
        Frame {
            t: inp.t,
            y: inp.y.as_ptr(),
            yp: inp.yp.as_ptr(),
            p: inp.p.as_ptr(),
            relations: inp.relations.as_ptr(),
            d: inp.d.as_ptr(),
            pre: inp.pre.as_ptr(),
            tables: self.tables.as_ptr(),
            cj,
            values,
        }
    }

    fn run(&self, functions: &[ChunkFn], frame: &Frame, spill: &mut [f64], out: &mut [f64]) {
        for f in functions {
            // SAFETY: `frame` checked the slices against what the code reads and writes.
            unsafe { f(frame, spill.as_mut_ptr(), out.as_mut_ptr()) };
        }
    }
}

/// One more than the largest index each input kind is read at.
fn reads(tape: &Tape) -> [usize; 6] {
    let mut reads = [0usize; 6];
    for op in &tape.ops {
        let (kind, k) = match *op {
            Op::Y(k) => (0, k),
            Op::Yp(k) => (1, k),
            Op::P(k) => (2, k),
            Op::Rel(k) => (3, k),
            Op::D(k) => (4, k),
            Op::Pre(k) => (5, k),
            _ => continue,
        };
        reads[kind] = reads[kind].max(k as usize + 1);
    }
    reads
}

struct Imports {
    f1: FuncId,
    f2: FuncId,
    pow: FuncId,
    powi: FuncId,
    table: FuncId,
    table_partials: FuncId,
}

struct Generator<'m> {
    module: &'m mut JITModule,
    imports: Imports,
    ctx: cranelift_codegen::Context,
    fctx: FunctionBuilderContext,
    chunk_sig: Signature,
    next: u32,
}

impl<'m> Generator<'m> {
    fn new(module: &'m mut JITModule) -> Result<Self, String> {
        let ptr = module.target_config().pointer_type();
        let sig = |module: &JITModule, params: &[types::Type], ret: bool| {
            let mut s = module.make_signature();
            s.params.extend(params.iter().map(|&t| AbiParam::new(t)));
            if ret {
                s.returns.push(AbiParam::new(types::F64));
            }
            s
        };
        let (f64t, i32t) = (types::F64, types::I32);
        let import = |module: &mut JITModule, name: &str, params: &[types::Type], ret: bool| {
            let s = sig(module, params, ret);
            module
                .declare_function(name, Linkage::Import, &s)
                .map_err(|e| e.to_string())
        };
        let imports = Imports {
            f1: import(module, "ehac_f1", &[i32t, f64t], true)?,
            f2: import(module, "ehac_f2", &[i32t, f64t, f64t], true)?,
            pow: import(module, "ehac_pow", &[f64t, f64t], true)?,
            powi: import(module, "ehac_powi", &[f64t, i32t], true)?,
            table: import(module, "ehac_table", &[ptr, i32t, f64t, f64t, i32t], true)?,
            table_partials: import(module, "ehac_table_partials", &[ptr, i32t, f64t, f64t, ptr], false)?,
        };
        let chunk_sig = sig(module, &[ptr, ptr, ptr], false);
        Ok(Generator {
            ctx: module.make_context(),
            module,
            imports,
            fctx: FunctionBuilderContext::new(),
            chunk_sig,
            next: 0,
        })
    }

    /// Declares and defines the chunks of one tape.
    fn tape(&mut self, tape: &Tape) -> Result<Vec<FuncId>, String> {
        let n = tape.ops.len();
        // The last chunk reading each register: values read beyond their own chunk spill.
        let mut last_use = vec![0usize; n];
        for (i, op) in tape.ops.iter().enumerate() {
            for a in op.operands() {
                last_use[a as usize] = last_use[a as usize].max(i / CHUNK);
            }
        }
        let mut outputs_of: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (j, &r) in tape.outputs.iter().enumerate() {
            outputs_of[r as usize].push(j as u32);
        }
        // Both partials of a 2-D table at the same point (a Jacobian's two entries of
        // one lookup) come from one call: partner[i] is the other one's index.
        let mut first: std::collections::HashMap<(u32, u32, u32), usize> = std::collections::HashMap::new();
        let mut partner = vec![usize::MAX; n];
        for (i, op) in tape.ops.iter().enumerate() {
            if let Op::Table(k, a, c, deriv @ (1 | 2)) = *op {
                if !tape.tables[k as usize].is_2d() {
                    continue;
                }
                let other = Op::Table(k, a, c, 3 - deriv);
                match first.get(&(k, a, c)) {
                    Some(&j) if tape.ops[j] == other && j / CHUNK == i / CHUNK && partner[j] == usize::MAX => {
                        partner[i] = j;
                        partner[j] = i;
                    }
                    Some(_) => {}
                    None => {
                        first.insert((k, a, c), i);
                    }
                }
            }
        }
        let mut ids = Vec::new();
        for start in (0..n.max(1)).step_by(CHUNK) {
            let end = (start + CHUNK).min(n);
            let id = self.chunk(tape, start..end, &last_use, &outputs_of, &partner)?;
            ids.push(id);
        }
        Ok(ids)
    }

    /// Functions that assemble Jacobian nonzeros from the outputs, `CHUNK` at a time.
    fn assembly(&mut self, nonzeros: &[(Option<u32>, Option<u32>)]) -> Result<Vec<FuncId>, String> {
        let mut ids = Vec::new();
        for (c, part) in nonzeros.chunks(CHUNK).enumerate() {
            let id = self.declare()?;
            let ptr = self.module.target_config().pointer_type();
            let mut b = FunctionBuilder::new(&mut self.ctx.func, &mut self.fctx);
            let [frame, _, out] = entry(&mut b)?;
            let mem = MemFlagsData::trusted();
            let cj = b.ins().load(types::F64, mem, frame, offset_of!(Frame, cj) as i32);
            let values = b.ins().load(ptr, mem, frame, offset_of!(Frame, values) as i32);
            let zero = b.ins().f64const(0.0);
            for (k, &(dy, dyp)) in part.iter().enumerate() {
                let get = |b: &mut FunctionBuilder, o: Option<u32>| match o {
                    Some(o) => b.ins().load(types::F64, mem, out, (o * 8) as i32),
                    None => zero,
                };
                let (dy, dyp) = (get(&mut b, dy), get(&mut b, dyp));
                let scaled = b.ins().fmul(cj, dyp);
                let value = b.ins().fadd(dy, scaled);
                b.ins().store(mem, value, values, ((c * CHUNK + k) * 8) as i32);
            }
            b.ins().return_(&[]);
            b.finalize(self.module.target_config());
            self.define(id)?;
            ids.push(id);
        }
        Ok(ids)
    }

    /// Declares the next function with the chunk signature and prepares the context.
    fn declare(&mut self) -> Result<FuncId, String> {
        let name = format!("chunk{}", self.next);
        self.next += 1;
        let id = self
            .module
            .declare_function(&name, Linkage::Local, &self.chunk_sig)
            .map_err(|e| e.to_string())?;
        self.ctx.func.signature = self.chunk_sig.clone();
        self.ctx.func.name = UserFuncName::user(0, id.as_u32());
        Ok(id)
    }

    fn define(&mut self, id: FuncId) -> Result<(), String> {
        self.module
            .define_function(id, &mut self.ctx)
            .map_err(|e| format!("{e:?}"))?;
        self.module.clear_context(&mut self.ctx);
        Ok(())
    }

    fn chunk(
        &mut self,
        tape: &Tape,
        range: std::ops::Range<usize>,
        last_use: &[usize],
        outputs_of: &[Vec<u32>],
        partner: &[usize],
    ) -> Result<FuncId, String> {
        let id = self.declare()?;
        let ptr = self.module.target_config().pointer_type();
        let mut b = FunctionBuilder::new(&mut self.ctx.func, &mut self.fctx);
        let imports = [
            self.imports.f1,
            self.imports.f2,
            self.imports.pow,
            self.imports.powi,
            self.imports.table,
            self.imports.table_partials,
        ]
        .map(|f| self.module.declare_func_in_func(f, b.func));
        let [f1_ref, f2_ref, pow_ref, powi_ref, table_ref, partials_ref] = imports;
        let [frame, spill, out] = entry(&mut b)?;
        let pair_slot = b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 16, 3));
        let mut paired: std::collections::HashMap<usize, Value> = std::collections::HashMap::new();
        let mem = MemFlagsData::trusted();
        let field = |b: &mut FunctionBuilder, offset: usize| b.ins().load(ptr, mem, frame, offset as i32);
        let (y, yp, p, rel, d, pre, tables) = (
            field(&mut b, offset_of!(Frame, y)),
            field(&mut b, offset_of!(Frame, yp)),
            field(&mut b, offset_of!(Frame, p)),
            field(&mut b, offset_of!(Frame, relations)),
            field(&mut b, offset_of!(Frame, d)),
            field(&mut b, offset_of!(Frame, pre)),
            field(&mut b, offset_of!(Frame, tables)),
        );
        let t = b.ins().load(types::F64, mem, frame, offset_of!(Frame, t) as i32);
        let chunk = range.start / CHUNK;
        let mut local: Vec<Value> = Vec::with_capacity(range.len());
        let mut reloaded: std::collections::HashMap<u32, Value> = std::collections::HashMap::new();
        let load = |b: &mut FunctionBuilder, base: Value, k: u32| b.ins().load(types::F64, mem, base, (k * 8) as i32);
        let zero = b.ins().f64const(0.0);
        let one = b.ins().f64const(1.0);
        let as_f64 = |b: &mut FunctionBuilder, c: Value| b.ins().select(c, one, zero);
        for i in range.clone() {
            let mut r = |b: &mut FunctionBuilder, k: u32| -> Value {
                if (k as usize) >= range.start {
                    local[k as usize - range.start]
                } else {
                    *reloaded.entry(k).or_insert_with(|| load(b, spill, k))
                }
            };
            let value = match tape.ops[i] {
                Op::Y(k) => load(&mut b, y, k),
                Op::Yp(k) => load(&mut b, yp, k),
                Op::P(k) => load(&mut b, p, k),
                Op::D(k) => load(&mut b, d, k),
                Op::Pre(k) => load(&mut b, pre, k),
                Op::Time => t,
                Op::Const(c) => b.ins().f64const(c),
                Op::Rel(k) => {
                    let byte = b.ins().load(types::I8, mem, rel, k as i32);
                    as_f64(&mut b, byte)
                }
                Op::Neg(a) => {
                    let a = r(&mut b, a);
                    b.ins().fneg(a)
                }
                Op::Add(a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    b.ins().fadd(a, c)
                }
                Op::Sub(a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    b.ins().fsub(a, c)
                }
                Op::Mul(a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    b.ins().fmul(a, c)
                }
                Op::Div(a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    b.ins().fdiv(a, c)
                }
                Op::Powi(a, n) => {
                    let a = r(&mut b, a);
                    powi(&mut b, a, n, powi_ref)
                }
                Op::Pow(a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    call(&mut b, pow_ref, &[a, c])
                }
                Op::F1(f, a) => {
                    let a = r(&mut b, a);
                    match f {
                        Func1::Sqrt => b.ins().sqrt(a),
                        Func1::Abs => b.ins().fabs(a),
                        _ => {
                            let code = b.ins().iconst(types::I32, code_of(&Func1::ALL, f));
                            call(&mut b, f1_ref, &[code, a])
                        }
                    }
                }
                Op::F2(f, a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    // `min` and `max` too: which zero `f64::min` returns for ±0 is
                    // up to its lowering, and the bits must agree.
                    let code = b.ins().iconst(types::I32, code_of(&Func2::ALL, f));
                    call(&mut b, f2_ref, &[code, a, c])
                }
                Op::Cmp(op, a, c) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    let cc = match op {
                        CmpOp::Lt => FloatCC::LessThan,
                        CmpOp::Le => FloatCC::LessThanOrEqual,
                        CmpOp::Gt => FloatCC::GreaterThan,
                        CmpOp::Ge => FloatCC::GreaterThanOrEqual,
                        CmpOp::Eq => FloatCC::Equal,
                        CmpOp::Ne => FloatCC::NotEqual,
                    };
                    let flag = b.ins().fcmp(cc, a, c);
                    as_f64(&mut b, flag)
                }
                Op::And(a, c) | Op::Or(a, c) => {
                    let (x, z) = (r(&mut b, a), r(&mut b, c));
                    let fx = b.ins().fcmp(FloatCC::NotEqual, x, zero);
                    let fz = b.ins().fcmp(FloatCC::NotEqual, z, zero);
                    let flag = if matches!(tape.ops[i], Op::And(..)) {
                        b.ins().band(fx, fz)
                    } else {
                        b.ins().bor(fx, fz)
                    };
                    as_f64(&mut b, flag)
                }
                Op::Not(a) => {
                    let a = r(&mut b, a);
                    let flag = b.ins().fcmp(FloatCC::Equal, a, zero);
                    as_f64(&mut b, flag)
                }
                Op::Select(c, a, e) => {
                    let (c, a, e) = (r(&mut b, c), r(&mut b, a), r(&mut b, e));
                    let flag = b.ins().fcmp(FloatCC::NotEqual, c, zero);
                    b.ins().select(flag, a, e)
                }
                Op::Table(..) if paired.contains_key(&i) => paired.remove(&i).unwrap_or(zero),
                Op::Table(k, a, c, deriv) if partner[i] != usize::MAX => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    let k = b.ins().iconst(types::I32, i64::from(k));
                    let at = b.ins().stack_addr(ptr, pair_slot, 0);
                    b.ins().call(partials_ref, &[tables, k, a, c, at]);
                    let da = b.ins().stack_load(ptr, types::F64, pair_slot, 0);
                    let db = b.ins().stack_load(ptr, types::F64, pair_slot, 8);
                    let (mine, theirs) = if deriv == 1 { (da, db) } else { (db, da) };
                    paired.insert(partner[i], theirs);
                    mine
                }
                Op::Table(k, a, c, deriv) => {
                    let (a, c) = (r(&mut b, a), r(&mut b, c));
                    let k = b.ins().iconst(types::I32, i64::from(k));
                    let deriv = b.ins().iconst(types::I32, i64::from(deriv));
                    call(&mut b, table_ref, &[tables, k, a, c, deriv])
                }
            };
            local.push(value);
            if last_use[i] > chunk {
                b.ins().store(mem, value, spill, (i * 8) as i32);
            }
            for &j in &outputs_of[i] {
                b.ins().store(mem, value, out, (j * 8) as i32);
            }
        }
        b.ins().return_(&[]);
        b.finalize(self.module.target_config());
        self.define(id)?;
        Ok(id)
    }
}

/// Opens the function's one block and returns its parameters `(frame, spill, out)`.
fn entry(b: &mut FunctionBuilder) -> Result<[Value; 3], String> {
    let block = b.create_block();
    b.append_block_params_for_function_params(block);
    b.switch_to_block(block);
    b.seal_block(block);
    match *b.block_params(block) {
        [frame, spill, out] => Ok([frame, spill, out]),
        _ => Err("chunk signature".into()),
    }
}

fn call(b: &mut FunctionBuilder, f: cranelift_codegen::ir::FuncRef, args: &[Value]) -> Value {
    let inst = b.ins().call(f, args);
    b.inst_results(inst)[0]
}

fn code_of<T: PartialEq>(all: &[T], f: T) -> i64 {
    all.iter().position(|g| *g == f).unwrap_or_default() as i64
}

/// `x^n` by the square-and-multiply loop of `f64::powi` (compiler-rt's `__powidf2`),
/// unrolled for the known `n`, so the result has the same bits.
fn powi(b: &mut FunctionBuilder, x: Value, n: i32, powi_ref: cranelift_codegen::ir::FuncRef) -> Value {
    if n.unsigned_abs() > 64 {
        let n = b.ins().iconst(types::I32, i64::from(n));
        return call(b, powi_ref, &[x, n]);
    }
    let mut e = n.unsigned_abs();
    let mut base = x;
    let mut r: Option<Value> = None;
    loop {
        if e & 1 == 1 {
            r = Some(match r {
                None => base,
                Some(r) => b.ins().fmul(r, base),
            });
        }
        e /= 2;
        if e == 0 {
            break;
        }
        base = b.ins().fmul(base, base);
    }
    let r = r.unwrap_or_else(|| b.ins().f64const(1.0));
    if n < 0 {
        let one = b.ins().f64const(1.0);
        b.ins().fdiv(one, r)
    } else {
        r
    }
}
