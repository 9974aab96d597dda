//! Prints `core PERIPH REG ADDRESS` for the Cortex-M4 system registers the
//! STM32G4 port uses, taken from the cortex-m crate's register blocks
//! (ARMv7-M layout). The stm32g4 crate is a dependency only so that cargo
//! fetches its source for tests/stm32g4/svd_extract.py.
use core::ptr::addr_of;
use cortex_m::peripheral::{DCB, DWT, FPU, NVIC, SCB, SYST};

fn line(p: &str, r: &str, a: usize) {
    println!("core {} {} 0x{:08x}", p, r, a);
}

fn main() {
    unsafe {
        line("SCB", "ICSR", addr_of!((*SCB::PTR).icsr) as usize);
        line("SCB", "VTOR", addr_of!((*SCB::PTR).vtor) as usize);
        line("SCB", "AIRCR", addr_of!((*SCB::PTR).aircr) as usize);
        line("SCB", "SCR", addr_of!((*SCB::PTR).scr) as usize);
        line("SCB", "CCR", addr_of!((*SCB::PTR).ccr) as usize);
        line("SCB", "SHPR", addr_of!((*SCB::PTR).shpr) as usize);
        line("SCB", "SHCSR", addr_of!((*SCB::PTR).shcsr) as usize);
        line("SCB", "CFSR", addr_of!((*SCB::PTR).cfsr) as usize);
        line("SCB", "HFSR", addr_of!((*SCB::PTR).hfsr) as usize);
        line("SCB", "CPACR", addr_of!((*SCB::PTR).cpacr) as usize);
        line("NVIC", "ISER", addr_of!((*NVIC::PTR).iser) as usize);
        line("NVIC", "ICER", addr_of!((*NVIC::PTR).icer) as usize);
        line("NVIC", "ISPR", addr_of!((*NVIC::PTR).ispr) as usize);
        line("NVIC", "ICPR", addr_of!((*NVIC::PTR).icpr) as usize);
        line("NVIC", "IPR", addr_of!((*NVIC::PTR).ipr) as usize);
        line("SYST", "CSR", addr_of!((*SYST::PTR).csr) as usize);
        line("SYST", "RVR", addr_of!((*SYST::PTR).rvr) as usize);
        line("SYST", "CVR", addr_of!((*SYST::PTR).cvr) as usize);
        line("FPU", "FPCCR", addr_of!((*FPU::PTR).fpccr) as usize);
        line("DWT", "CTRL", addr_of!((*DWT::PTR).ctrl) as usize);
        line("DWT", "CYCCNT", addr_of!((*DWT::PTR).cyccnt) as usize);
        line("DCB", "DEMCR", addr_of!((*DCB::PTR).demcr) as usize);
    }
}
