//! The memory bound of the DDS input: a sample larger than the limit is refused before
//! RustDDS reassembles it, by a socket filter on the participant's UDP sockets.
//!
//! Why a socket filter: RustDDS 0.15 allocates (and zero-fills) the whole sample the
//! first DATA_FRAG announces (`sampleSize`, up to 4 GiB, read from the wire) in its
//! fragment assembler, keeps up to 128 such buffers per writer for 10 s, and offers no
//! setting or hook to bound them: neither the reader QoS (history depth and resource
//! limits count samples, not bytes) nor the socket receive buffer (fragments arrive
//! one datagram at a time) bounds what one sample may claim. So the kernel refuses the
//! datagrams first: a classic BPF program attached to each of the participant's UDP
//! sockets (`SO_ATTACH_FILTER`) walks the RTPS submessages of a datagram and drops it
//! when a DATA_FRAG announces a sample over the limit. The assembler never sees one
//! fragment of such a sample, so it allocates nothing for it.
//!
//! What is refused is counted: the kernel counts every datagram a socket drops (the
//! filter's and those a full receive buffer loses) in the socket's `sk_drops`, read
//! with `SO_MEMINFO` ([`SocketDrops`]). A refused sample never reaches the reader; the
//! writer's later samples are then held back by RustDDS (reliable, in order) until the
//! writer gives the sample up (its history moves past it and it sends a GAP), when the
//! jump in its sequence numbers is counted in `inputs_lost` like any other gap.

use std::os::fd::RawFd;

/// The RTPS submessage id of DATA_FRAG.
const DATA_FRAG: u32 = 0x16;
/// "RTPS", the first four bytes of every RTPS message, big endian.
const RTPS_MAGIC: u32 = 0x5254_5053;
/// Length of the RTPS message header, bytes.
const RTPS_HEADER: u32 = 20;
/// Offset of `sampleSize` in a DATA_FRAG submessage (after the submessage header,
/// extraFlags, octetsToInlineQos, readerId, writerId, writerSN, fragmentStartingNum,
/// fragmentsInSubmessage and fragmentSize), bytes.
const SAMPLE_SIZE_AT: u32 = 32;
/// Submessages of one datagram the filter reads; a datagram with more passes (RTPS
/// writers put INFO_DST, INFO_TS and then the DATA_FRAGs first).
const STEPS: usize = 8;
/// Where the UDP payload starts in what a UDP socket filter sees: the filter runs on
/// the datagram with its 8-byte UDP header.
const UDP_HEADER: u32 = 8;

/// Classic BPF opcodes (linux/filter.h).
mod op {
    pub const LD: u16 = 0x00;
    pub const LDX: u16 = 0x01;
    pub const ST: u16 = 0x02;
    pub const ALU: u16 = 0x04;
    pub const JMP: u16 = 0x05;
    pub const RET: u16 = 0x06;
    pub const MISC: u16 = 0x07;
    pub const W: u16 = 0x00;
    pub const H: u16 = 0x08;
    pub const B: u16 = 0x10;
    pub const IMM: u16 = 0x00;
    pub const ABS: u16 = 0x20;
    pub const IND: u16 = 0x40;
    pub const MEM: u16 = 0x60;
    pub const LEN: u16 = 0x80;
    pub const ADD: u16 = 0x00;
    pub const OR: u16 = 0x40;
    pub const AND: u16 = 0x50;
    pub const LSH: u16 = 0x60;
    pub const JA: u16 = 0x00;
    pub const JEQ: u16 = 0x10;
    pub const JGT: u16 = 0x20;
    pub const JGE: u16 = 0x30;
    pub const K: u16 = 0x00;
    pub const X: u16 = 0x08;
    pub const TAX: u16 = 0x00;
    pub const TXA: u16 = 0x80;
}

/// One instruction of a classic BPF program (`struct sock_filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Insn {
    /// Opcode.
    pub code: u16,
    /// Jump offset when true.
    pub jt: u8,
    /// Jump offset when false.
    pub jf: u8,
    /// Constant.
    pub k: u32,
}

/// One instruction before its labels are resolved: opcode, the labels of a
/// conditional jump (true, false), the constant, the label of an unconditional jump.
type Pending = (u16, Option<usize>, Option<usize>, u32, Option<usize>);

/// A program under construction: jumps name labels, resolved at the end.
#[derive(Default)]
struct Asm {
    code: Vec<Pending>,
    labels: Vec<Option<usize>>,
}

impl Asm {
    fn label(&mut self) -> usize {
        self.labels.push(None);
        self.labels.len() - 1
    }
    fn here(&mut self, l: usize) {
        self.labels[l] = Some(self.code.len());
    }
    fn op(&mut self, code: u16, k: u32) {
        self.code.push((code, None, None, k, None));
    }
    /// A conditional jump on `A` against `k` (or X).
    fn jmp(&mut self, code: u16, k: u32, t: usize, f: usize) {
        self.code.push((code, Some(t), Some(f), k, None));
    }
    /// An unconditional jump.
    fn ja(&mut self, to: usize) {
        self.code.push((op::JMP | op::JA, None, None, 0, Some(to)));
    }
    fn finish(self) -> Vec<Insn> {
        let at = |l: usize| self.labels[l].expect("every label is placed");
        self.code
            .iter()
            .enumerate()
            .map(|(i, &(code, t, f, k, ja))| {
                let rel = |l: usize| {
                    let d = at(l) - (i + 1);
                    u8::try_from(d).expect("conditional jumps stay within one step")
                };
                Insn {
                    code,
                    jt: t.map_or(0, rel),
                    jf: f.map_or(0, rel),
                    k: ja.map_or(k, |l| (at(l) - (i + 1)) as u32),
                }
            })
            .collect()
    }
}

/// The filter program: passes every datagram except an RTPS message with a DATA_FRAG
/// whose `sampleSize` exceeds `max_sample_bytes` (either byte order, up to `STEPS` (8)
/// submessages read). A datagram that is not RTPS, is cut short, or has more
/// submessages passes: RustDDS deals with it as before.
pub fn fragment_filter(max_sample_bytes: u32) -> Vec<Insn> {
    use op::*;
    let mut a = Asm::default();
    // M[0] = length; the RTPS magic, else pass.
    a.op(LD | W | LEN, 0);
    a.op(ST, 0);
    let (magic, short) = (a.label(), a.label());
    a.jmp(JMP | JGE | K, UDP_HEADER + RTPS_HEADER + 4, magic, short);
    a.here(short);
    a.op(RET | K, u32::MAX);
    a.here(magic);
    a.op(LD | W | ABS, UDP_HEADER);
    let (first, other) = (a.label(), a.label());
    a.jmp(JMP | JEQ | K, RTPS_MAGIC, first, other);
    a.here(other);
    a.op(RET | K, u32::MAX);
    a.here(first);
    a.op(LDX | W | IMM, UDP_HEADER + RTPS_HEADER);
    for _ in 0..STEPS {
        // X: where this submessage starts (M[1]).
        let (acc, drp) = (a.label(), a.label());
        let (l1, frag, hdr, f1, fle, fbe, cmp, le, be, join, next) = (
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
            a.label(),
        );
        a.op(MISC | TXA, 0);
        a.op(ST, 1);
        a.op(ALU | ADD | K, 4);
        a.op(LDX | W | MEM, 0);
        a.jmp(JMP | JGT | X, 0, acc, l1);
        a.here(l1);
        a.op(LDX | W | MEM, 1);
        a.op(LD | B | IND, 0);
        a.jmp(JMP | JEQ | K, DATA_FRAG, frag, hdr);
        // A DATA_FRAG: its sampleSize, in the byte order of its E flag.
        a.here(frag);
        a.op(MISC | TXA, 0);
        a.op(ALU | ADD | K, SAMPLE_SIZE_AT + 4);
        a.op(LDX | W | MEM, 0);
        a.jmp(JMP | JGT | X, 0, acc, f1);
        a.here(f1);
        a.op(LDX | W | MEM, 1);
        a.op(LD | B | IND, 1);
        a.op(ALU | AND | K, 1);
        a.jmp(JMP | JEQ | K, 1, fle, fbe);
        a.here(fbe);
        a.op(LD | W | IND, SAMPLE_SIZE_AT);
        a.ja(cmp);
        a.here(fle);
        for (i, slot) in [(3u32, 2u32), (2, 3), (1, 4)] {
            a.op(LD | B | IND, SAMPLE_SIZE_AT + i);
            a.op(ALU | LSH | K, 8 * i);
            a.op(ST, slot);
        }
        a.op(LD | B | IND, SAMPLE_SIZE_AT);
        for slot in [2u32, 3, 4] {
            a.op(LDX | W | MEM, slot);
            a.op(ALU | OR | X, 0);
        }
        a.op(LDX | W | MEM, 1);
        a.here(cmp);
        a.jmp(JMP | JGT | K, max_sample_bytes, drp, hdr);
        // On to the next submessage: octetsToNextHeader, in the byte order of E.
        a.here(hdr);
        a.op(LD | B | IND, 1);
        a.op(ALU | AND | K, 1);
        a.jmp(JMP | JEQ | K, 1, le, be);
        a.here(be);
        a.op(LD | H | IND, 2);
        a.ja(join);
        a.here(le);
        a.op(LD | B | IND, 3);
        a.op(ALU | LSH | K, 8);
        a.op(ST, 2);
        a.op(LD | B | IND, 2);
        a.op(LDX | W | MEM, 2);
        a.op(ALU | OR | X, 0);
        a.op(LDX | W | MEM, 1);
        a.here(join);
        // 0: the last submessage, to the end of the message.
        let step = a.label();
        a.jmp(JMP | JEQ | K, 0, acc, step);
        a.here(step);
        a.op(ALU | ADD | K, 4);
        a.op(ALU | ADD | X, 0);
        a.op(MISC | TAX, 0);
        a.ja(next);
        a.here(acc);
        a.op(RET | K, u32::MAX);
        a.here(drp);
        a.op(RET | K, 0);
        a.here(next);
    }
    // More submessages than the filter reads: pass.
    a.op(RET | K, u32::MAX);
    a.finish()
}

/// `SO_ATTACH_FILTER` and `SO_MEMINFO` (asm-generic/socket.h; libc does not export
/// them for every Linux target).
#[cfg(target_os = "linux")]
const SO_ATTACH_FILTER: libc::c_int = 26;
#[cfg(target_os = "linux")]
const SO_MEMINFO: libc::c_int = 55;

/// Attaches `prog` to the socket `fd`.
#[cfg(target_os = "linux")]
pub fn attach(fd: RawFd, prog: &[Insn]) -> std::io::Result<()> {
    let mut f: Vec<libc::sock_filter> = prog
        .iter()
        .map(|i| libc::sock_filter {
            code: i.code,
            jt: i.jt,
            jf: i.jf,
            k: i.k,
        })
        .collect();
    let fprog = libc::sock_fprog {
        len: f.len() as libc::c_ushort,
        filter: f.as_mut_ptr(),
    };
    // SAFETY: `fprog` points at `f`, alive for the call; the kernel copies it.
    let r = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            SO_ATTACH_FILTER,
            (&fprog as *const libc::sock_fprog).cast(),
            std::mem::size_of::<libc::sock_fprog>() as libc::socklen_t,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Datagrams the kernel dropped on socket `fd` since it was made (`SK_MEMINFO_DROPS`).
#[cfg(target_os = "linux")]
pub fn socket_drops(fd: RawFd) -> std::io::Result<u64> {
    let mut m = [0u32; 9];
    let mut len = std::mem::size_of_val(&m) as libc::socklen_t;
    // SAFETY: `m` has room for `len` bytes; the kernel writes at most that.
    let r = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            SO_MEMINFO,
            m.as_mut_ptr().cast(),
            &mut len,
        )
    };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(u64::from(m[libc::SK_MEMINFO_DROPS as usize]))
}

/// The UDP port a socket is bound to, if `fd` is a bound UDP socket.
#[cfg(target_os = "linux")]
fn udp_port(fd: RawFd) -> Option<u16> {
    let mut ty: libc::c_int = 0;
    let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
    // SAFETY: `ty` has room for one c_int.
    let r = unsafe {
        libc::getsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_TYPE,
            (&mut ty as *mut libc::c_int).cast(),
            &mut len,
        )
    };
    if r != 0 || ty != libc::SOCK_DGRAM {
        return None;
    }
    // SAFETY: a zeroed sockaddr_storage is valid; getsockname writes at most `len`.
    let mut ss: libc::sockaddr_storage = unsafe { std::mem::zeroed() };
    let mut len = std::mem::size_of::<libc::sockaddr_storage>() as libc::socklen_t;
    let r = unsafe {
        libc::getsockname(
            fd,
            (&mut ss as *mut libc::sockaddr_storage).cast(),
            &mut len,
        )
    };
    if r != 0 {
        return None;
    }
    match libc::c_int::from(ss.ss_family) {
        libc::AF_INET => {
            // SAFETY: the family says it is a sockaddr_in.
            let sin =
                unsafe { &*(&ss as *const libc::sockaddr_storage).cast::<libc::sockaddr_in>() };
            Some(u16::from_be(sin.sin_port))
        }
        libc::AF_INET6 => {
            // SAFETY: the family says it is a sockaddr_in6.
            let sin6 =
                unsafe { &*(&ss as *const libc::sockaddr_storage).cast::<libc::sockaddr_in6>() };
            Some(u16::from_be(sin6.sin6_port))
        }
        _ => None,
    }
}

/// The four UDP ports of RTPS participant `participant` in `domain` (RTPS 2.5 9.6.1.1,
/// RustDDS `network::constant`): discovery multicast and unicast, user-traffic
/// multicast and unicast.
pub fn participant_ports(domain: u16, participant: u16) -> [u16; 4] {
    let base = 7400 + 250 * domain;
    [
        base,
        base + 10 + 2 * participant,
        base + 1,
        base + 11 + 2 * participant,
    ]
}

/// The participant's UDP sockets with the filter attached, whose drops are counted.
#[derive(Debug, Default)]
pub struct SocketDrops {
    fds: Vec<RawFd>,
    last: u64,
}

impl SocketDrops {
    /// Attaches [`fragment_filter`] of `max_sample_bytes` to every UDP socket of this
    /// process bound to one of `ports` (the participant's; RustDDS opens them when the
    /// participant is built). Err: no such socket, or the kernel refused the filter.
    #[cfg(target_os = "linux")]
    pub fn attach(ports: &[u16], max_sample_bytes: u32) -> std::io::Result<SocketDrops> {
        let prog = fragment_filter(max_sample_bytes);
        let mut fds = Vec::new();
        for e in std::fs::read_dir("/proc/self/fd")? {
            let Some(fd) = e?
                .file_name()
                .to_str()
                .and_then(|s| s.parse::<RawFd>().ok())
            else {
                continue;
            };
            if udp_port(fd).is_some_and(|p| ports.contains(&p)) {
                attach(fd, &prog)?;
                fds.push(fd);
            }
        }
        if fds.is_empty() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("no UDP socket of this process is bound to the DDS ports {ports:?}"),
            ));
        }
        let mut d = SocketDrops { fds, last: 0 };
        d.last = d.total();
        Ok(d)
    }

    /// Not on Linux: no filter (RustDDS's own behaviour).
    #[cfg(not(target_os = "linux"))]
    pub fn attach(_ports: &[u16], _max_sample_bytes: u32) -> std::io::Result<SocketDrops> {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "DDS socket filters need Linux",
        ))
    }

    /// Sockets filtered.
    pub fn sockets(&self) -> usize {
        self.fds.len()
    }

    fn total(&self) -> u64 {
        #[cfg(target_os = "linux")]
        {
            self.fds
                .iter()
                .filter_map(|fd| socket_drops(*fd).ok())
                .sum()
        }
        #[cfg(not(target_os = "linux"))]
        0
    }

    /// Datagrams dropped since the last call.
    pub fn take_new(&mut self) -> u64 {
        let t = self.total();
        let n = t.saturating_sub(self.last);
        self.last = t;
        n
    }
}

/// Gives freed heap memory back to the system (glibc keeps it in its arenas otherwise:
/// after a burst of large samples the daemon's resident size would stay at the peak).
pub fn trim_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only walks glibc's own arenas.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::net::UdpSocket;

    /// An RTPS message: header, INFO_TS, one DATA_FRAG announcing `size` bytes.
    fn rtps(size: u32, little: bool) -> Vec<u8> {
        let mut m = b"RTPS\x02\x05\x01\x0f".to_vec();
        m.extend_from_slice(&[7; 12]);
        let u16b = |v: u16| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let u32b = |v: u32| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let e = u8::from(little);
        m.extend_from_slice(&[0x09, e]);
        m.extend_from_slice(&u16b(8));
        m.extend_from_slice(&[1; 8]);
        let payload = [5u8; 64];
        m.extend_from_slice(&[0x16, e]);
        m.extend_from_slice(&u16b(32 + 4 + payload.len() as u16));
        m.extend_from_slice(&[0, 0]);
        m.extend_from_slice(&u16b(28));
        m.extend_from_slice(&[0; 8]); // reader, writer ids
        m.extend_from_slice(&[0; 8]); // writer SN
        m.extend_from_slice(&u32b(1)); // fragment starting number
        m.extend_from_slice(&u16b(1)); // fragments in submessage
        m.extend_from_slice(&u16b(64)); // fragment size
        m.extend_from_slice(&u32b(size));
        m.extend_from_slice(&payload);
        m
    }

    #[test]
    fn the_filter_drops_only_data_frags_of_oversized_samples_and_counts_them() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(std::time::Duration::from_millis(300)))
            .unwrap();
        let port = rx.local_addr().unwrap().port();
        let mut d = SocketDrops::attach(&[port], 1000).unwrap();
        assert_eq!(d.sockets(), 1);
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let passes = |msg: &[u8]| {
            tx.send_to(msg, ("127.0.0.1", port)).unwrap();
            let mut buf = [0u8; 2048];
            rx.recv(&mut buf).is_ok()
        };
        assert!(passes(&rtps(1000, true)), "at the limit");
        assert!(passes(&rtps(999, false)));
        assert!(!passes(&rtps(1001, true)), "little endian over the limit");
        assert!(!passes(&rtps(64 << 20, false)), "big endian over the limit");
        assert!(passes(b"not RTPS at all, a datagram like any other"));
        assert!(
            passes(&rtps(64 << 20, true)[..40]),
            "cut short: RustDDS's to judge"
        );
        assert_eq!(d.take_new(), 2);
        assert_eq!(d.take_new(), 0);
    }

    #[test]
    fn participant_ports_follow_the_rtps_formula() {
        assert_eq!(participant_ports(0, 0), [7400, 7410, 7401, 7411]);
        assert_eq!(participant_ports(8, 2), [9400, 9414, 9401, 9415]);
    }
}
