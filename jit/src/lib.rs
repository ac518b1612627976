//! Native code for the compiler's tapes, through Cranelift.
//!
//! A [`NativeTape`] computes exactly what [`Tape::eval`] computes (the same
//! operations in the same order, so the same bits) without the interpreter's
//! dispatch: every register becomes an SSA value the register allocator keeps in
//! machine registers where it can. Parameters stay inputs read from their slots,
//! so a compiled model still runs with new parameter values unchanged.
//!
//! Stretches of a tape that repeat one pattern (many instances of a component)
//! become loops over the repetitions (module `rolled`), so the code stays small
//! however large the model; the rest is cut into functions of [`CHUNK`]
//! operations, so code generation stays linear in the tape length. A value one
//! function hands to a later one goes through a spill slot; a loop hands values
//! from one repetition to the next in registers. Elementary functions but `sqrt` and `abs` (`min` and
//! `max` included), `pow` and table lookups are calls into the same Rust functions
//! the interpreter uses.
//!
//! This crate and the solver's IDA wrapper are the only places with `unsafe`:
//! here, to call the generated code and to read the inputs through raw pointers.
#![allow(unsafe_code)]

use std::mem::offset_of;
use std::sync::Arc;

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{
    types, AbiParam, BlockArg, FuncRef, InstBuilder, MemFlagsData, Signature, StackSlotData, StackSlotKind,
    UserFuncName, Value,
};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{default_libcall_names, FuncId, Linkage, Module};
use ehac_compiler::expr::{eval_f1, eval_f2, CmpOp, Func1, Func2};
use ehac_compiler::table::Table;
use ehac_compiler::tape::{Inputs, Op, Tape};
use rolled::{input_index, Advance, Origin, Run, Values, INPUT};
use rustc_hash::FxHashMap as HashMap;

mod rolled;

/// Operations per generated function.
pub const CHUNK: usize = 4096;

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
    /// For Jacobians: IDA's `cj`.
    cj: f64,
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
    /// How many of `chunks` are loops over a repeated stretch of the tape.
    loops: usize,
    tables: Vec<Table>,
    spill: usize,
    outputs: usize,
    /// One more than the largest index read of y, y', p, relations, d and pre.
    reads: [usize; 6],
    _code: Arc<Code>,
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
        Self::compile_all(&[tape]).map(|mut v| v.remove(0))
    }

    /// Generates native code for several tapes into one block of executable memory.
    pub fn compile_all(tapes: &[&Tape]) -> Result<Vec<NativeTape>, String> {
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
        let generated: Vec<Generated> = tapes.iter().map(|tape| gen.tape(tape)).collect::<Result<_, String>>()?;
        drop(gen);
        module.finalize_definitions().map_err(|e| e.to_string())?;
        let chunks: Vec<Vec<ChunkFn>> = generated
            .iter()
            .map(|g| {
                g.functions
                    .iter()
                    .map(|&id| {
                        let ptr = module.get_finalized_function(id);
                        // SAFETY: the function was generated with `ChunkFn`'s signature.
                        unsafe { std::mem::transmute::<*const u8, ChunkFn>(ptr) }
                    })
                    .collect()
            })
            .collect();
        let code = Arc::new(Code(Some(module)));
        Ok(tapes
            .iter()
            .zip(generated)
            .zip(chunks)
            .map(|((tape, generated), chunks)| NativeTape {
                chunks,
                loops: generated.loops,
                tables: tape.tables.clone(),
                spill: generated.spill,
                outputs: tape.outputs.len(),
                reads: reads(tape),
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

    /// How many repeated stretches of the tape run as loops (see the `rolled` module).
    pub fn loops(&self) -> usize {
        self.loops
    }

    /// Evaluates the tape's outputs into `out`, as [`Tape::eval`] does.
    ///
    /// Panics if an input slice is shorter than the tape reads, or `spill` or `out`
    /// shorter than [`NativeTape::scratch`] and [`NativeTape::outputs`]: the
    /// generated code does not check bounds, so this does it once per call.
    pub fn eval(&self, inp: &Inputs, spill: &mut [f64], out: &mut [f64]) {
        let frame = self.frame(inp, spill, out);
        for f in &self.chunks {
            // SAFETY: `frame` checked the slices against what the code reads and writes.
            unsafe { f(&frame, spill.as_mut_ptr(), out.as_mut_ptr()) };
        }
    }

    fn frame(&self, inp: &Inputs, spill: &[f64], out: &[f64]) -> Frame {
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
            cj: inp.cj,
        }
    }
}

/// Which input slice an operation reads (y, y', p, relations, d, pre, in the
/// order of [`Frame`]) and at which index.
fn input_slot(op: &Op) -> Option<(usize, u32)> {
    match *op {
        Op::Y(k) => Some((0, k)),
        Op::Yp(k) => Some((1, k)),
        Op::P(k) => Some((2, k)),
        Op::Rel(k) => Some((3, k)),
        Op::D(k) => Some((4, k)),
        Op::Pre(k) => Some((5, k)),
        _ => None,
    }
}

/// One more than the largest index each input kind is read at.
fn reads(tape: &Tape) -> [usize; 6] {
    let mut reads = [0usize; 6];
    for (kind, k) in tape.ops.iter().filter_map(input_slot) {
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

    /// Declares and defines the functions of one tape, in the order they run: loops
    /// over its repeated stretches, straight-line chunks of the rest. Returns them
    /// and the number of spill slots they need.
    fn tape(&mut self, tape: &Tape) -> Result<Generated, String> {
        let values = Values::new(tape);
        let runs = rolled::runs(tape, &values);
        let mut pieces = Vec::new();
        let straight = |from: usize, to: usize, pieces: &mut Vec<Piece>| {
            for start in (from..to).step_by(CHUNK) {
                pieces.push(Piece::Straight(start..(start + CHUNK).min(to)));
            }
        };
        let mut at = 0;
        for run in &runs {
            straight(at, run.start, &mut pieces);
            pieces.push(Piece::Loop(run));
            at = run.end();
        }
        straight(at, values.len(), &mut pieces);
        let spilled = spilled(tape, &values, &pieces);
        let spill = if spilled.contains(&true) { values.len() } else { 0 };
        let mut ids = Vec::new();
        for piece in &pieces {
            ids.push(match piece {
                Piece::Straight(range) => self.straight(tape, &values, range.clone(), &spilled)?,
                Piece::Loop(run) => self.rolled(tape, &values, run, &spilled)?,
            });
        }
        if ids.is_empty() {
            ids.push(self.straight(tape, &values, 0..0, &spilled)?);
        }
        Ok(Generated {
            functions: ids,
            spill,
            loops: runs.len(),
        })
    }

    /// Opens a function with the chunk signature: its entry block, the imports and
    /// the input pointers.
    fn open<'b>(&'b mut self) -> Result<(FuncId, FunctionBuilder<'b>, [Value; 3], Context), String> {
        let id = self.declare()?;
        let mut b = FunctionBuilder::new(&mut self.ctx.func, &mut self.fctx);
        let calls = [
            self.imports.f1,
            self.imports.f2,
            self.imports.pow,
            self.imports.powi,
            self.imports.table,
            self.imports.table_partials,
        ]
        .map(|f| self.module.declare_func_in_func(f, b.func));
        let ptr = self.module.target_config().pointer_type();
        let params = entry(&mut b)?;
        let cx = Context::new(&mut b, params[0], ptr, calls);
        Ok((id, b, params, cx))
    }

    fn close(&mut self, id: FuncId) -> Result<FuncId, String> {
        self.define(id)?;
        Ok(id)
    }

    /// Straight-line code for the values `range`.
    fn straight(
        &mut self,
        tape: &Tape,
        values: &Values,
        range: std::ops::Range<usize>,
        spilled: &[bool],
    ) -> Result<FuncId, String> {
        let target = self.module.target_config();
        let (id, mut b, [_, spill, out], cx) = self.open()?;
        let partner = partners(tape, values, range.clone());
        let mut paired: HashMap<usize, Value> = HashMap::default();
        let mut local: Vec<Value> = Vec::with_capacity(range.len());
        let mut reloaded: HashMap<u32, Value> = HashMap::default();
        let mut inputs: HashMap<u32, Value> = HashMap::default();
        for c in range.clone() {
            let r = values.regs[c];
            let op = &tape.ops[r as usize];
            let mut arg = |b: &mut FunctionBuilder, a: u32| -> Value {
                let v = values.index[a as usize];
                if v == INPUT {
                    *inputs
                        .entry(a)
                        .or_insert_with(|| cx.read(b, &tape.ops[a as usize], None))
                } else if v as usize >= range.start {
                    local[v as usize - range.start]
                } else {
                    *reloaded.entry(v).or_insert_with(|| load(b, spill, v))
                }
            };
            let value = match *op {
                _ if input_index(op).is_some() => cx.read(&mut b, op, None),
                Op::Table(..) if paired.contains_key(&c) => paired.remove(&c).unwrap_or(cx.zero),
                Op::Table(k, x, z, deriv) if partner[c - range.start] != usize::MAX => {
                    let (x, z) = (arg(&mut b, x), arg(&mut b, z));
                    let (da, db) = cx.partials(&mut b, k, x, z);
                    let (mine, theirs) = if deriv == 1 { (da, db) } else { (db, da) };
                    paired.insert(partner[c - range.start], theirs);
                    mine
                }
                _ => {
                    let mut args = [cx.zero; 3];
                    for (slot, a) in op.operands().enumerate() {
                        args[slot] = arg(&mut b, a);
                    }
                    cx.operation(&mut b, op, args)
                }
            };
            local.push(value);
            if spilled[c] {
                b.ins().store(MEM, value, spill, (c * 8) as i32);
            }
            for &j in values.outputs_of(r) {
                b.ins().store(MEM, value, out, (j * 8) as i32);
            }
        }
        b.ins().return_(&[]);
        b.finalize(target);
        self.close(id)
    }

    /// A loop over the repetitions of `run`, its body the pattern: repetition `s`
    /// reads the inputs at the pattern's indices advanced `s` times by their steps.
    fn rolled(&mut self, tape: &Tape, values: &Values, run: &Run, spilled: &[bool]) -> Result<FuncId, String> {
        let target = self.module.target_config();
        let (id, mut b, [_, spill, out], cx) = self.open()?;
        let operand = |a: u32| values.index[a as usize] as usize;
        let op_at = |j: usize| &tape.ops[values.regs[run.start + j] as usize];
        // Values of the repetition before, passed on in block parameters instead of
        // through memory; the first repetition gets those before the run.
        let mut carried: Vec<usize> = Vec::new();
        for (j, step) in run.steps.iter().enumerate() {
            for (a, advance) in op_at(j).operands().zip(step.operands) {
                if let (Advance::Moves, Origin::Before(from)) = (advance, run.origin(operand(a))) {
                    if !carried.contains(&from) {
                        carried.push(from);
                    }
                }
            }
        }
        let body = b.create_block();
        let exit = b.create_block();
        let s = b.append_block_param(body, types::I64);
        let mut entry_args: Vec<BlockArg> = vec![b.ins().iconst(types::I64, 0).into()];
        for &from in &carried {
            b.append_block_param(body, types::F64);
            entry_args.push(load(&mut b, spill, (run.start + from - run.period) as u32).into());
        }
        let dummy = b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 8, 3));
        b.ins().jump(body, &entry_args);
        b.switch_to_block(body);
        let before: Vec<Value> = b.block_params(body)[1..].to_vec();
        let moved = |b: &mut FunctionBuilder, base: Value, bytes: i64| {
            let offset = b.ins().imul_imm_s(s, bytes);
            b.ins().iadd(base, offset)
        };
        // The spill slots of this repetition's values.
        let spill_here = moved(&mut b, spill, (run.period * 8) as i64);
        let mut local: Vec<Value> = Vec::with_capacity(run.period);
        let mut inputs: HashMap<(u32, i64), Value> = HashMap::default();
        let mut at_exit: Vec<(Value, usize)> = Vec::new();
        for (j, step) in run.steps.iter().enumerate() {
            let c = run.start + j;
            let r = values.regs[c];
            let op = op_at(j);
            let value = match step.operands[0] {
                Advance::By(stride) if input_index(op).is_some() => cx.read(&mut b, op, Some((s, stride))),
                _ => {
                    let mut args = [cx.zero; 3];
                    for (slot, a) in op.operands().enumerate() {
                        let v = operand(a);
                        args[slot] = match step.operands[slot] {
                            Advance::By(stride) => *inputs
                                .entry((a, stride))
                                .or_insert_with(|| cx.read(&mut b, &tape.ops[a as usize], Some((s, stride)))),
                            Advance::Moves => match run.origin(v) {
                                Origin::Here(from) => local[from],
                                Origin::Before(from) => before[carried.iter().position(|&f| f == from).unwrap_or(0)],
                                Origin::Earlier => load(&mut b, spill_here, v as u32),
                            },
                            Advance::Fixed => load(&mut b, spill, v as u32),
                        };
                    }
                    cx.operation(&mut b, op, args)
                }
            };
            local.push(value);
            // Stored from the first repetition a later one or function reads. Most
            // values read after a run are of its last repetition only: those leave
            // the loop as arguments of the exit block, which stores them once; others
            // are stored before that to a slot nobody reads.
            match (0..run.count).position(|k| spilled[c + k * run.period]) {
                Some(last) if last + 1 == run.count && last > 0 => {
                    b.append_block_param(exit, types::F64);
                    at_exit.push((value, c + last * run.period));
                }
                Some(first) => {
                    let slot = b.ins().iadd_imm_s(spill_here, (c * 8) as i64);
                    let at = if first == 0 {
                        slot
                    } else {
                        let nowhere = b.ins().stack_addr(cx.ptr, dummy, 0);
                        let needed = b.ins().icmp_imm_s(IntCC::SignedGreaterThanOrEqual, s, first as i64);
                        b.ins().select(needed, slot, nowhere)
                    };
                    b.ins().store(MEM, value, at, 0);
                }
                None => {}
            }
            for (&o, &stride) in values.outputs_of(r).iter().zip(&step.outputs) {
                let base = moved(&mut b, out, stride * 8);
                b.ins().store(MEM, value, base, (o * 8) as i32);
            }
        }
        let next = b.ins().iadd_imm_s(s, 1);
        let mut next_args: Vec<BlockArg> = vec![next.into()];
        next_args.extend(carried.iter().map(|&from| BlockArg::from(local[from])));
        let exit_args: Vec<BlockArg> = at_exit.iter().map(|&(v, _)| v.into()).collect();
        let more = b.ins().icmp_imm_s(IntCC::SignedLessThan, next, run.count as i64);
        b.ins().brif(more, body, &next_args, exit, &exit_args);
        b.seal_block(body);
        b.seal_block(exit);
        b.switch_to_block(exit);
        let last: Vec<Value> = b.block_params(exit).to_vec();
        for (&value, &(_, v)) in last.iter().zip(&at_exit) {
            b.ins().store(MEM, value, spill, (v * 8) as i32);
        }
        b.ins().return_(&[]);
        b.finalize(target);
        self.close(id)
    }
}

/// The functions generated for one tape.
struct Generated {
    functions: Vec<FuncId>,
    spill: usize,
    loops: usize,
}

/// A generated function's share of a tape.
enum Piece<'r> {
    Straight(std::ops::Range<usize>),
    Loop(&'r Run),
}

/// The values some later function or repetition reads: they go through spill slots.
fn spilled(tape: &Tape, values: &Values, pieces: &[Piece]) -> Vec<bool> {
    let mut spilled = vec![false; values.len()];
    for piece in pieces {
        match piece {
            Piece::Straight(range) => {
                for c in range.clone() {
                    for a in tape.ops[values.regs[c] as usize].operands() {
                        let v = values.index[a as usize];
                        if v != INPUT && (v as usize) < range.start {
                            spilled[v as usize] = true;
                        }
                    }
                }
            }
            Piece::Loop(run) => {
                for (j, step) in run.steps.iter().enumerate() {
                    let op = &tape.ops[values.regs[run.start + j] as usize];
                    if input_index(op).is_some() {
                        continue;
                    }
                    for (a, advance) in op.operands().zip(step.operands) {
                        let v = values.index[a as usize] as usize;
                        match (advance, run.origin(v)) {
                            (Advance::Moves, Origin::Earlier) => {
                                for k in 0..run.count {
                                    spilled[v + k * run.period] = true;
                                }
                            }
                            (Advance::Moves, Origin::Before(_)) | (Advance::Fixed, _) => spilled[v] = true,
                            (Advance::Moves, Origin::Here(_)) | (Advance::By(_), _) => {}
                        }
                    }
                }
            }
        }
    }
    spilled
}

/// Both partials of a 2-D table at the same point (a Jacobian's two entries of one
/// lookup) come from one call when both are in `range`: the partner of each, as an
/// index into `range`, or `usize::MAX`.
fn partners(tape: &Tape, values: &Values, range: std::ops::Range<usize>) -> Vec<usize> {
    let mut first: HashMap<(u32, u32, u32), usize> = HashMap::default();
    let mut partner = vec![usize::MAX; range.len()];
    for c in range.clone() {
        let i = c - range.start;
        if let Op::Table(k, a, z, deriv @ (1 | 2)) = tape.ops[values.regs[c] as usize] {
            if !tape.tables[k as usize].is_2d() {
                continue;
            }
            let other = Op::Table(k, a, z, 3 - deriv);
            match first.get(&(k, a, z)) {
                Some(&j) if tape.ops[values.regs[range.start + j] as usize] == other && partner[j] == usize::MAX => {
                    partner[i] = j;
                    partner[j] = i;
                }
                Some(_) => {}
                None => {
                    first.insert((k, a, z), i);
                }
            }
        }
    }
    partner
}

const MEM: MemFlagsData = MemFlagsData::trusted();

fn load(b: &mut FunctionBuilder, base: Value, slot: u32) -> Value {
    b.ins().load(types::F64, MEM, base, (slot * 8) as i32)
}

/// What the code of one function reads: the input pointers, loaded once at its
/// entry, and the functions it calls.
struct Context {
    t: Value,
    cj: Value,
    /// y, y', p, relations, d, pre.
    inputs: [Value; 6],
    tables: Value,
    zero: Value,
    one: Value,
    ptr: types::Type,
    pair_slot: cranelift_codegen::ir::StackSlot,
    calls: [FuncRef; 6],
}

impl Context {
    fn new(b: &mut FunctionBuilder, frame: Value, ptr: types::Type, calls: [FuncRef; 6]) -> Context {
        let mut field = |offset: usize| b.ins().load(ptr, MEM, frame, offset as i32);
        let inputs = [
            field(offset_of!(Frame, y)),
            field(offset_of!(Frame, yp)),
            field(offset_of!(Frame, p)),
            field(offset_of!(Frame, relations)),
            field(offset_of!(Frame, d)),
            field(offset_of!(Frame, pre)),
        ];
        let tables = field(offset_of!(Frame, tables));
        let t = b.ins().load(types::F64, MEM, frame, offset_of!(Frame, t) as i32);
        let cj = b.ins().load(types::F64, MEM, frame, offset_of!(Frame, cj) as i32);
        let pair_slot = b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 16, 3));
        Context {
            t,
            cj,
            inputs,
            tables,
            zero: b.ins().f64const(0.0),
            one: b.ins().f64const(1.0),
            ptr,
            pair_slot,
            calls,
        }
    }

    fn flag(&self, b: &mut FunctionBuilder, c: Value) -> Value {
        b.ins().select(c, self.one, self.zero)
    }

    /// An input read; in a loop, `(s, stride)` advances its index `s` times by `stride`.
    fn read(&self, b: &mut FunctionBuilder, op: &Op, moved: Option<(Value, i64)>) -> Value {
        let (kind, k) = match *op {
            Op::Time => return self.t,
            Op::Cj => return self.cj,
            Op::Const(c) => return b.ins().f64const(c),
            _ => input_slot(op).unwrap_or_else(|| unreachable!("not an input read: {op:?}")),
        };
        let size = if kind == 3 { 1 } else { 8 };
        let base = match moved {
            Some((s, stride)) if stride != 0 => {
                let offset = b.ins().imul_imm_s(s, stride * size);
                b.ins().iadd(self.inputs[kind], offset)
            }
            _ => self.inputs[kind],
        };
        if kind == 3 {
            let byte = b.ins().load(types::I8, MEM, base, k as i32);
            self.flag(b, byte)
        } else {
            b.ins().load(types::F64, MEM, base, (k * 8) as i32)
        }
    }

    /// Both partials of 2-D table `k` at `(a, c)`, from one call.
    fn partials(&self, b: &mut FunctionBuilder, k: u32, a: Value, c: Value) -> (Value, Value) {
        let k = b.ins().iconst(types::I32, i64::from(k));
        let at = b.ins().stack_addr(self.ptr, self.pair_slot, 0);
        b.ins().call(self.calls[5], &[self.tables, k, a, c, at]);
        let da = b.ins().stack_load(self.ptr, types::F64, self.pair_slot, 0);
        let db = b.ins().stack_load(self.ptr, types::F64, self.pair_slot, 8);
        (da, db)
    }

    /// An operation other than an input read, on its operands' values.
    fn operation(&self, b: &mut FunctionBuilder, op: &Op, args: [Value; 3]) -> Value {
        let [f1_ref, f2_ref, pow_ref, powi_ref, table_ref, _] = self.calls;
        let [a, c, e] = args;
        match *op {
            Op::Neg(_) => b.ins().fneg(a),
            Op::Add(..) => b.ins().fadd(a, c),
            Op::Sub(..) => b.ins().fsub(a, c),
            Op::Mul(..) => b.ins().fmul(a, c),
            Op::Div(..) => b.ins().fdiv(a, c),
            Op::Powi(_, n) => powi(b, a, n, powi_ref),
            Op::Pow(..) => call(b, pow_ref, &[a, c]),
            Op::F1(Func1::Sqrt, _) => b.ins().sqrt(a),
            Op::F1(Func1::Abs, _) => b.ins().fabs(a),
            Op::F1(f, _) => {
                let code = b.ins().iconst(types::I32, code_of(&Func1::ALL, f));
                call(b, f1_ref, &[code, a])
            }
            Op::F2(f, ..) => {
                // `min` and `max` too: which zero `f64::min` returns for ±0 is up to
                // its lowering, and the bits must agree.
                let code = b.ins().iconst(types::I32, code_of(&Func2::ALL, f));
                call(b, f2_ref, &[code, a, c])
            }
            Op::Cmp(cmp, ..) => {
                let cc = match cmp {
                    CmpOp::Lt => FloatCC::LessThan,
                    CmpOp::Le => FloatCC::LessThanOrEqual,
                    CmpOp::Gt => FloatCC::GreaterThan,
                    CmpOp::Ge => FloatCC::GreaterThanOrEqual,
                    CmpOp::Eq => FloatCC::Equal,
                    CmpOp::Ne => FloatCC::NotEqual,
                };
                let flag = b.ins().fcmp(cc, a, c);
                self.flag(b, flag)
            }
            Op::And(..) | Op::Or(..) => {
                let fa = b.ins().fcmp(FloatCC::NotEqual, a, self.zero);
                let fc = b.ins().fcmp(FloatCC::NotEqual, c, self.zero);
                let flag = if matches!(op, Op::And(..)) {
                    b.ins().band(fa, fc)
                } else {
                    b.ins().bor(fa, fc)
                };
                self.flag(b, flag)
            }
            Op::Not(_) => {
                let flag = b.ins().fcmp(FloatCC::Equal, a, self.zero);
                self.flag(b, flag)
            }
            Op::Select(..) => {
                let flag = b.ins().fcmp(FloatCC::NotEqual, a, self.zero);
                b.ins().select(flag, c, e)
            }
            Op::Table(k, _, _, deriv) => {
                let k = b.ins().iconst(types::I32, i64::from(k));
                let deriv = b.ins().iconst(types::I32, i64::from(deriv));
                call(b, table_ref, &[self.tables, k, a, c, deriv])
            }
            Op::Y(_) | Op::Yp(_) | Op::P(_) | Op::Time | Op::Cj | Op::Const(_) | Op::Rel(_) | Op::D(_) | Op::Pre(_) => {
                unreachable!("an input read: {op:?}")
            }
        }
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
