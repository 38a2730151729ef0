/* Vector table and reset handler: enable the FPU, then newlib's crt0 (_start). */
extern void _start(void);
extern unsigned long __stack;
void reset_handler(void);
static void fault(void) { for (;;) {} }
__attribute__((section(".vectors"), used)) static void (*const vectors[16])(void) = {
  (void (*)(void))(&__stack), reset_handler, fault, fault, fault, fault, fault, 0, 0, 0, 0,
  fault, fault, 0, fault, fault};
void reset_handler(void) {
  *(volatile unsigned long *)0xE000ED88UL |= 0xFUL << 20; /* CPACR: CP10, CP11 full access */
  __asm volatile("dsb\n isb");
  _start();
}
