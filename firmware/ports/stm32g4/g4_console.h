/* g4_console.h: USART2 console (see g4_console.c). Main loop only. */
#ifndef G4_CONSOLE_H
#define G4_CONSOLE_H

#include <stdint.h>

void g4_console_init(void);
void g4_console_putc(char c);                     /* queued; sent by g4_console_poll */
void g4_console_poll(void);                       /* main loop: sends one queued character */
extern uint32_t g4_console_dropped;
void g4_console_puts(const char *s);
void g4_console_putu(uint32_t v);
void g4_console_kv(const char *key, uint32_t v); /* " key=value" */
int g4_console_getc(void);                        /* -1 when nothing received */

#endif
