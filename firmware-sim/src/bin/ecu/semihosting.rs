//! Arm semihosting (AArch64: `HLT #0xF000`, operation in w0, parameter block address in x1,
//! result in x0). QEMU implements it with `-semihosting`: files are the host's, relative to
//! QEMU's working directory.

const SYS_OPEN: u32 = 0x01;
const SYS_CLOSE: u32 = 0x02;
const SYS_WRITE: u32 = 0x05;
const SYS_READ: u32 = 0x06;
const SYS_FLEN: u32 = 0x0C;
const SYS_ERRNO: u32 = 0x13;
const SYS_EXIT: u32 = 0x18;
/// `ADP_Stopped_ApplicationExit`: with a subcode, the exit status.
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x20026;

/// fopen modes (the semihosting spec's table): "rb" and "wb".
pub const MODE_READ: usize = 1;
pub const MODE_WRITE: usize = 5;

fn call(op: u32, block: &[usize]) -> isize {
    let ret: isize;
    // SAFETY: a semihosting trap; the host reads `block` (and the buffers it points to, which
    // the callers keep alive and sized as the block says) and writes only x0 and those buffers.
    unsafe {
        core::arch::asm!(
            "hlt #0xf000",
            inout("x0") op as usize => ret,
            in("x1") block.as_ptr(),
            options(nostack)
        );
    }
    ret
}

fn errno() -> i32 {
    call(SYS_ERRNO, &[]) as i32
}

/// An open host file.
pub struct File(usize);

impl File {
    /// Opens `name` (no NUL; at most 255 bytes) in `mode`.
    pub fn open(name: &[u8], mode: usize) -> Result<File, i32> {
        let mut z = [0u8; 256];
        if name.len() >= z.len() {
            return Err(-1);
        }
        z[..name.len()].copy_from_slice(name);
        match call(SYS_OPEN, &[z.as_ptr() as usize, mode, name.len()]) {
            -1 => Err(errno()),
            h => Ok(File(h as usize)),
        }
    }

    pub fn len(&self) -> Result<usize, i32> {
        match call(SYS_FLEN, &[self.0]) {
            -1 => Err(errno()),
            n => Ok(n as usize),
        }
    }

    /// Fills as much of `buf` as the file holds; returns the bytes read.
    pub fn read(&self, buf: &mut [u8]) -> Result<usize, i32> {
        match call(SYS_READ, &[self.0, buf.as_mut_ptr() as usize, buf.len()]) {
            n if n < 0 || n as usize > buf.len() => Err(errno()),
            not_read => Ok(buf.len() - not_read as usize),
        }
    }

    pub fn write_all(&self, bytes: &[u8]) -> Result<(), i32> {
        write_handle(self.0, bytes)
    }

    /// The handle, kept open for the rest of the run.
    pub fn into_handle(self) -> usize {
        let h = self.0;
        core::mem::forget(self);
        h
    }
}

/// Writes all of `bytes` to an open handle.
pub fn write_handle(handle: usize, bytes: &[u8]) -> Result<(), i32> {
    match call(SYS_WRITE, &[handle, bytes.as_ptr() as usize, bytes.len()]) {
        0 => Ok(()),
        _ => Err(errno()),
    }
}

impl Drop for File {
    fn drop(&mut self) {
        call(SYS_CLOSE, &[self.0]);
    }
}

/// Ends the program with `status` (QEMU exits with it).
pub fn exit(status: u32) -> ! {
    call(SYS_EXIT, &[ADP_STOPPED_APPLICATION_EXIT, status as usize]);
    loop {
        core::hint::spin_loop();
    }
}
