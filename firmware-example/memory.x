/* QEMU's mps2-an386 (hw/arm/mps2.c): SSRAM1, 4 MiB at 0x0000_0000, holds the image (the
   "flash"); SSRAM2/3, 4 MiB at 0x2000_0000, is the RAM. The budgets of a robot controller
   (flash <= 512 KiB, RAM with stack <= 128 KiB) are checked from the measured figures, not
   enforced here. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM : ORIGIN = 0x20000000, LENGTH = 4M
}
